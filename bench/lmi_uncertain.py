"""Benchmark of the Ch. 8 polytopic reference-model LMI (Ding 2008, Alg. 8.2, (8.37)–(8.39)).

Part 1: LMI size and solve time of the book's block-diagonal SDP and of the full-P analysis LMI at the unified gain
(the step the refinement repeats, in the output-aware coordinates it is solved in, its BRL matrices re-checked here with
numpy) against n (4, 8, 16) and the number of vertices (2, 8, 32), with the
Schur-complement interior-point method (IPM, fdi_cli.numerics.sdp), Clarabel and SCS (status, γ, re-verified or not;
an LMI beyond the IPM's size is refused before it is assembled, naming its size; the sparse solvers are not run where
they were measured to take minutes without a verified point, see SKIP, unless --all).
Part 2: on seeded random polytopic plants (n = 2..10, 2–8 vertices), the certified γ_ref of
refmodel-polytopic against the nominal unified design applied to the same uncertain plant: its worst
vertex gain (an uncertified lower bound of its worst case) and its full-P certificate.

Part 2 runs every plant twice, with ``lyapunov: common`` (one P, the book's Alg. 8.2) and ``vertex`` (the default
refinement with vertex-dependent Lyapunov matrices), each design in a child process with a time limit.

``--gamma-search``: CPU time of hminus-hinf-polytopic's default γ search beside the design at the γ it found.

``--design``: the wall and CPU time of whole refmodel-polytopic designs for n = 4, 8, 16 and 2, 8, 32 vertices beside
one plain BRL LMI of the same size (the building block), measured in the same run, and the table of their ratios
(design CPU / BRL CPU); a design none of whose LMIs fits the interior-point method is refused by size before any
LMI (n = 16 with 8 and 32 vertices).

Run:  .venv/bin/python bench/lmi_uncertain.py [--quick] [--design | --gamma-search | --part1 | --part2] [--timeout=SECONDS] [--seeds=A-B | --seeds=I,J,…]
      [--modes=common,vertex] [--cpu-clock]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def random_polytopic(seed, n, nv):
    """The seeded polytopic plants of the Ch. 8 tests (tests/conftest.py), n states, nv vertices."""
    from conftest import random_polytopic_plant

    return random_polytopic_plant(seed, n=n, nv=nv)


#: the sparse solvers are not run where they were measured to take minutes without a verified point (part 1 then
#: runs in minutes; --all runs every solver): (largest LMI size, rows × unknowns, they are run on, the measurement)
SKIP = {"SCS": (5e3, "beyond 5e3 rows × unknowns SCS (first order) takes minutes without a verified point (71 s and "
                     "no verified point at n = 4 with 8 vertices)"),
        "CLARABEL": (2e5, "beyond 2e5 rows × unknowns Clarabel takes minutes per solve (76-239 s and no verified "
                          "point at n = 16 with 8 and 32 vertices)")}
ALL = "--all" in sys.argv


def _skipped(solver: str, rows: int, unknowns: int) -> str | None:
    """Why ``solver`` is not run on an LMI of ``rows`` rows and ``unknowns`` unknowns (None: it is run)."""
    if ALL or solver not in SKIP or rows * unknowns <= SKIP[solver][0]:
        return None
    return f"not run: {SKIP[solver][1]} (--all runs it)"


def _timed(fn):
    """(wall seconds, CPU seconds of this process, (γ, status)) of one solve."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        g, st = fn()
        out = f"{g:.6g}", st + " (verified)"
    except Exception as exc:  # noqa: BLE001
        msg = str(exc)
        out = "-", f"FAILED: {msg[msg.find('TooLarge'):].rstrip(')') if 'TooLarge' in msg else msg[:150]}"
    return time.perf_counter() - t0, time.process_time() - c0, out


def _brl_check(systems, P, gamma) -> str:
    """Independent check of a Lemma 8.2 certificate (CT, the bench's plants): the BRL matrix of (8.6) of every vertex
    at (P, γ) in the original coordinates, recomputed with numpy, [[AᵀP + PA, PB, Cᵀ], [·, −γI, Dᵀ], [·, ·, −γI]]:
    max over vertices of λ_max / ‖M‖₂ (≤ 1e-7: holds to that relative tolerance) and λ_min(P) / ‖P‖₂ (> 0)."""
    def brl(s):
        return np.block([[s.A.T @ P + P @ s.A, P @ s.B, s.C.T],
                         [s.B.T @ P, -gamma * np.eye(s.B.shape[1]), s.D.T],
                         [s.C, s.D, -gamma * np.eye(s.C.shape[0])]])

    worst = max(float(np.linalg.eigvalsh((M + M.T) / 2)[-1] / np.linalg.norm(M, 2)) for M in map(brl, systems))
    ev = np.linalg.eigvalsh((P + P.T) / 2)
    return f"own check: max λ_max(BRL)/‖BRL‖ = {worst:.1e}, λ_min(P)/‖P‖ = {ev[0] / ev[-1]:.1e}"


def part1(ns=(4, 8, 16), nvs=(2, 8, 32)):
    """Per (n, vertices): the book's block-diagonal SDP (one solve of Alg. 8.2) and the full-P analysis LMI at the
    nominal unified gain (Lemma 8.2 on the 3n-state error system: the step the refinement repeats), each with every
    solver."""
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.robust.error_system import refmodel_context
    from fdi_cli.design.robust.refmodel_lmis import _synth_blockdiag

    print("Part 1: size and time of the Alg. 8.2 SDP (block-diagonal P) and of the full-P analysis LMI (Lemma 8.2, "
          "3n states, at the unified gain)")
    print("(wall and CPU seconds of this process: on a shared machine the CPU time is the comparable one)")
    print(f"{'n':>3} {'verts':>5} {'LMI':>9} {'rows':>6} {'vars':>6} | {'solver':>8} {'time [s]':>9} {'cpu [s]':>8} "
          f"{'gamma':>10}  status")
    t_all, c_all = time.perf_counter(), time.process_time()
    for n in ns:
        for nv in nvs:
            plant, U = random_polytopic(100 + n + nv, n, nv)
            Lopt, Vopt, _ = reference_model(plant, {})
            m, k = plant.m, plant.ku + plant.kd + plant.kf
            sizes = {"Alg. 8.2": (nv * (3 * n + k + m), (2 * n) * (2 * n + 1) // 2 + n * (n + 1) // 2 + n * m + m * m + 1),
                     "analysis": (3 * n + nv * (3 * n + k + m), 3 * n * (3 * n + 1) // 2 + 1)}
            for solver in ("IPM", "CLARABEL", "SCS"):
                why = {name: _skipped(solver, *sizes[name]) for name in sizes}
                ctx, _ = refmodel_context(plant, Lopt, Vopt, {"solver": solver}, vertex_deltas=U.deltas(plant))
                systems = [dd.system(*ctx["ref"]) for dd in ctx["data"]]

                def blockdiag():
                    _, _, g, info = _synth_blockdiag(ctx)
                    return g, info["status"]

                def analysis():  # in the design's (output-aware) coordinates, as the refinement solves it
                    r = robust_hinf_polytopic(systems, solvers=(solver,))
                    return r["gamma_lmi"], f"{r['status']}, {_brl_check(systems, r['P'], r['gamma_lmi'])}"

                for name, fn in (("Alg. 8.2", blockdiag), ("analysis", analysis)):
                    rows, nvar = sizes[name]
                    if why[name]:
                        print(f"{n:>3} {nv:>5} {name:>9} {rows:>6} {nvar:>6} | {solver:>8} {'-':>9} {'-':>8} {'-':>10}  "
                              f"{why[name]}")
                        continue
                    dt, cpu, (gs, st) = _timed(fn)
                    print(f"{n:>3} {nv:>5} {name:>9} {rows:>6} {nvar:>6} | {solver:>8} {dt:>9.3f} {cpu:>8.3f} {gs:>10}  "
                          f"{st}")
                sys.stdout.flush()
    print(f"part 1: {time.perf_counter() - t_all:.0f} s wall, {time.process_time() - c_all:.0f} s CPU")


def design_times(ns=(4, 8, 16), nvs=(2, 8, 32)):
    """Per (n, vertices): the time of a whole refmodel-polytopic design (default options: the block-diagonal LMI,
    the refinement rounds within the work budget solve_budget, cut only by the 60 s wall-clock safety cap
    time_limit, and the d → r re-certification; refused by size before any LMI where neither the block-diagonal nor
    the analysis LMI fits the interior-point method) beside one plain BRL LMI of the same size (Lemma 7.8 on the
    3n-state error system at one vertex, at the unified gain, in the coordinates the design's analysis uses,
    interior-point method: the building block the design repeats), measured in the same run; ratio = design CPU /
    BRL CPU, printed per row and as an n × vertices table at the end."""
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.registry import get_method
    from fdi_cli.design.robust.error_system import refmodel_context

    print("Design times: refmodel-polytopic (default options) against one plain BRL LMI of the same size")
    print("(wall and CPU seconds of this process: on a shared machine the CPU time is the comparable one; "
          "ratio = design CPU / BRL CPU)")
    print(f"{'n':>3} {'verts':>5} | {'design [s]':>10} {'cpu [s]':>8} {'BRL cpu':>8} {'ratio':>7} | {'gamma_ref':>10}  outcome")
    table = {}
    for n in ns:
        for nv in nvs:
            plant, U = random_polytopic(100 + n + nv, n, nv)
            Lopt, Vopt, _ = reference_model(plant, {})
            ctx, _ = refmodel_context(plant, Lopt, Vopt, {}, vertex_deltas=U.deltas(plant))
            one = [ctx["data"][0].system(*ctx["ref"])]
            t0 = time.process_time()
            try:
                robust_hinf_polytopic(one, solvers=("IPM",))
                brl = "ok"
            except Exception as exc:  # noqa: BLE001
                brl = f"BRL failed: {str(exc)[:40]}"
            tb = time.process_time() - t0
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                res = get_method("refmodel-polytopic").design(plant, {})
                g, out = f"{res.checks['gamma_ref']:.6g}", ("time cap reached" if res.checks.get("time_limit_reached")
                                                            else "certified")
            except Exception as exc:  # noqa: BLE001
                msg = str(exc)
                g, out = "-", ("refused by size" if "refused by size" in msg else f"refused: {msg[:60]}")
            td, tc = time.perf_counter() - t0, time.process_time() - c0
            table[n, nv] = f"{tc / tb:.3g}" + ("*" if out == "time cap reached" else "s" if out == "refused by size"
                                              else "" if out == "certified" else "r")
            print(f"{n:>3} {nv:>5} | {td:>10.2f} {tc:>8.2f} {tb:>8.3f} {tc / tb:>7.0f} | {g:>10}  {out}"
                  + ("" if brl == "ok" else f" ({brl})"))
            sys.stdout.flush()
    print("\nratio design CPU / BRL CPU (* = the 60 s wall-clock cap reached, s = refused by size before any LMI, "
          "r = refused otherwise)")
    print(f"{'n / verts':>10} " + " ".join(f"{nv:>8}" for nv in nvs))
    for n in ns:
        print(f"{n:>10} " + " ".join(f"{table[n, nv]:>8}" for nv in nvs))


def gamma_search_times(seeds=(0, 2)):
    """hminus-hinf-polytopic (Ding 2008, Sec. 8.4.2) on the closed-loop model sets of the tests (n = 6, 7 models as a
    polytope; n = 12, 11 models): CPU time of the default design (γ searched: the estimate, the probes, the d → r
    certificate) beside the design at the γ it found, given (one solve and the same certificate), measured in the same
    run; ratio = search / given."""
    from dataclasses import replace

    from test_robust_multimodel import closed_loop_model_set

    from fdi_cli.design.registry import get_method
    from fdi_cli.errors import FdiError

    print("\nhminus-hinf-polytopic: default γ search vs the design at the γ found (CPU seconds, wall-clock cap off)")
    print(f"{'n':>3} {'models':>6} | {'search':>8} {'solves':>6} {'gamma':>9} {'bracket':>21} | {'given':>8} {'ratio':>6}")
    m = get_method("hminus-hinf-polytopic")
    for seed, n, count in ((0, 6, 7), (2, 12, 11))[:len(seeds)]:
        plant, poly, _ = closed_loop_model_set(seed, n=n, count=count)
        pp = replace(plant, meta={**plant.meta, "uncertainty": poly})
        c0 = time.process_time()
        try:
            c = m.design(pp, {"time_limit": 3600}).checks
        except FdiError as exc:
            print(f"{n:>3} {count:>6} | refused after {time.process_time() - c0:.1f} s: {str(exc)[:90]}")
            continue
        ts = time.process_time() - c0
        c0 = time.process_time()
        m.design(pp, {"gamma": c["gamma"]})
        tg = time.process_time() - c0
        lo, hi = c["gamma_search_bracket"]
        print(f"{n:>3} {count:>6} | {ts:>8.2f} {c['gamma_search_solves']:>6} {c['gamma']:>9.4g} "
              f"[{lo:>9.4g}, {hi:>9.4g}] | {tg:>8.2f} {ts / tg:>6.2f}")
        sys.stdout.flush()


def _cpu_clock():
    """An idle machine emulated on a loaded one: time.monotonic (the design's cap) becomes this process's CPU clock,
    and the sparse solvers' own time limits, which count wall seconds, are stretched by the process's wall/CPU ratio
    so far (an average: when the load falls during a sparse solve it gets more CPU than the cap left; measured
    2026-12-18 on seed 3, Clarabel's fallback of a full-P analysis ended 8 s of CPU past the cap)."""
    import fdi_cli.numerics.lmi as lmi

    w0, c0, plain = time.perf_counter(), time.process_time(), lmi._time_limits
    time.monotonic = time.process_time

    def stretched(name, deadline):
        load = max((time.perf_counter() - w0) / max(time.process_time() - c0, 1e-3), 1.0)
        return {k: v * load for k, v in plain(name, deadline).items()}

    lmi._time_limits = stretched


def _part2_case(seed, n, nv, lyapunov, time_limit, queue, cpu_clock=False):
    if cpu_clock:  # the design's wall-clock cap measured on this process's CPU clock: an idle machine emulated
        _cpu_clock()
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.design.registry import get_method
    from fdi_cli.design.robust.error_system import RefModelData
    from fdi_cli.errors import NumericsError
    from fdi_cli.numerics.deadline import Deadline

    plant, U = random_polytopic(500 + seed, n, nv)
    t0, w0 = time.process_time(), time.perf_counter()
    try:
        c = get_method("refmodel-polytopic").design(plant, {"lyapunov": lyapunov, "time_limit": time_limit}).checks
    except Exception as exc:  # noqa: BLE001
        queue.put(("failed", f"({time.process_time() - t0:.1f} s CPU, {time.perf_counter() - w0:.1f} s wall) "
                             f"{type(exc).__name__}: {str(exc)[:400]}"))
        return
    dt, wall = time.process_time() - t0, time.perf_counter() - w0
    try:  # the unified design's own common-P certificate, with the interior-point method (for n = 10 it may fail
        # numerically: nan; the sparse fallbacks took minutes there), capped at the design's time_limit
        uni = robust_hinf_polytopic([RefModelData(plant, c["L_opt"], c["V_opt"], d).system(c["L_opt"], c["V_opt"])
                                     for d in U.deltas(plant)], solvers=("IPM",),
                                    deadline=Deadline.after(time_limit))["gamma"]
    except NumericsError:
        uni = float("nan")
    queue.put(("ok", c["gamma_ref"], max(c["vertex_gains_ref"]), c["unified_worst_vertex_gain_ref"], uni, dt,
               c["time_limit_reached"], wall))


def part2(count=24, timeout=180.0, seeds=None, modes=("common", "vertex"), cpu_clock=False):
    """Each design runs in a child process with a time limit (large n with many vertices: minutes per SDP); the
    design's own wall-clock safety cap (option ``time_limit``) is half of it, so that it returns its best certified
    design (marked * in the table) before the process is stopped (the refinement otherwise ends at its work budget,
    option ``solve_budget``). ``seeds`` (a range) selects plants of the
    sequence, ``modes`` the Lyapunov options run. ``cpu_clock`` (``--cpu-clock``): the design's cap (time.monotonic)
    runs on the child's CPU clock, as on an idle machine (one BLAS thread: wall ≈ CPU there), and the child's own
    limit is then ten times ``timeout``, for a loaded machine."""
    import multiprocessing as mp

    print("\nPart 2: refmodel-polytopic vs the nominal unified design on the same polytope")
    print(f"(per design at most {timeout:g} s, wall-clock cap {timeout / 2:g} s, * = cap reached; 'common': one "
          "P as in Alg. 8.2, 'vertex': the default refinement)")
    print("(ratio_vtx = gamma_ref / unif. worst vtx, the criterion of #7: a certified bound against a lower bound; "
          "vtx/vtx = the worst vertex gains of the two designs, like for like)")
    print(f"{'seed':>4} {'n':>3} {'verts':>5} {'lyapunov':>8} {'gamma_ref':>10} {'ref worst vtx':>13} "
          f"{'unif. worst vtx':>15} {'unif. cert.':>11} {'ratio_vtx':>9} {'vtx/vtx':>7} {'ratio_cert':>10} "
          f"{'cpu [s]':>8} {'wall [s]':>8}")
    if cpu_clock:
        print("(--cpu-clock: the cap counts the CPU seconds of the design's process, as the wall seconds of an idle "
              "machine would)")
    ratios = {"common": [], "vertex": []}
    rng = np.random.default_rng(2024)
    ctx = mp.get_context("fork")
    for seed in range(count):
        n, nv = int(rng.integers(2, 11)), int(rng.integers(2, 9))
        if seeds is not None and seed not in seeds:
            continue
        for lyap in modes:
            q = ctx.Queue()
            proc = ctx.Process(target=_part2_case, args=(seed, n, nv, lyap, timeout / 2, q, cpu_clock))
            proc.start()
            proc.join(timeout * (10 if cpu_clock else 1))
            if proc.is_alive():
                proc.terminate()
                proc.join()
                print(f"{seed:>4} {n:>3} {nv:>5} {lyap:>8}  time limit ({timeout * (10 if cpu_clock else 1):g} s) reached")
                continue
            out = q.get() if not q.empty() else ("failed", f"exit code {proc.exitcode}")
            if out[0] != "ok":
                print(f"{seed:>4} {n:>3} {nv:>5} {lyap:>8}  FAILED: {out[1]}")
                continue
            _, g, rv, uv, uc, dt, budget, wall = out
            ratios[lyap].append((g / uv, rv / uv, g / uc))
            print(f"{seed:>4} {n:>3} {nv:>5} {lyap:>8} {g:>10.4g} {rv:>13.4g} {uv:>15.4g} {uc:>11.4g} {g / uv:>9.3f} "
                  f"{rv / uv:>7.3f} {g / uc:>10.3f} {dt:>8.2f}{'*' if budget else ' '} {wall:>7.2f}")
            sys.stdout.flush()
    q = lambda r: ", ".join(f"{p}%: {np.percentile(r, p):.3f}" for p in (0, 25, 50, 75, 100))  # noqa: E731
    for lyap, rs in ratios.items():
        if not rs:
            continue
        r_v, r_vv, r_c = np.array(rs).T
        print(f"\n{lyap}: ratio γ_ref / unified worst-vertex gain ({r_v.size} plants): {q(r_v)}; "
              f"≤ 1 in {np.mean(r_v <= 1):.0%}")
        print(f"{lyap}: ratio of the worst vertex gains, refmodel / unified ({r_vv.size} plants): {q(r_vv)}; "
              f"≤ 1 in {np.mean(r_vv <= 1 + 1e-6):.0%}")
        r_c = r_c[np.isfinite(r_c)]
        if r_c.size:
            print(f"{lyap}: ratio γ_ref / unified full-P certificate ({r_c.size} plants): {q(r_c)}; "
                  f"≤ 1 in {np.mean(r_c <= 1 + 1e-6):.0%}")


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    if "--gamma-search" in sys.argv:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "design" / "robust"))
        gamma_search_times(seeds=(0,) if quick else (0, 2))
        sys.exit(0)
    if "--design" in sys.argv:
        design_times(ns=(4, 8) if quick else (4, 8, 16), nvs=(2, 8) if quick else (2, 8, 32))
        sys.exit(0)
    if "--part2" not in sys.argv:
        part1(ns=(4, 8) if quick else (4, 8, 16), nvs=(2, 8) if quick else (2, 8, 32))
    if "--part1" not in sys.argv:
        def arg(name):
            return next((a.split("=", 1)[1] for a in sys.argv if a.startswith(f"--{name}=")), None)

        limit, sel, modes = arg("timeout"), arg("seeds"), arg("modes")
        seeds = (None if sel is None else [int(x) for x in sel.split(",")] if "," in sel
                 else range(int(sel.split("-")[0]), int(sel.split("-")[-1]) + 1))
        part2(8 if quick else 16, timeout=float(limit) if limit else (60.0 if quick else 180.0), seeds=seeds,
              modes=tuple(modes.split(",")) if modes else ("common", "vertex"), cpu_clock="--cpu-clock" in sys.argv)
