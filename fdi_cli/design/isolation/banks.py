"""Banks of residual generators for fault isolation (Ding 2008, Sec. 13.1.2 and 13.5).

Methods
-------
* ``dos`` — dedicated observer scheme (Sec. 13.5.1, Remark 13.7).
  Sensor faults: observer i uses only y_i and u, x̂_i' = A x̂_i + B u + L_i(y_i − C_i x̂_i − D_i u),
  r_i = y_i − C_i x̂_i − D_i u, so r_i sees only the sensor fault f_i among the sensor faults
  (signature I). Actuator faults: residual i is decoupled from the other inputs u_j, j ≠ i (treated
  as unknown inputs), so it reacts to f_i only.
* ``dos-modified`` — the modified DOS of Remark 13.8: when only some sensors can fail,
  observer i is driven by y_i, the fault-free outputs (option ``fault_free``; default: outputs without a
  declared sensor fault) and u, r_i = F_i(u, y_i, y_{k_f+1}, …, y_m); signature I on the sensors that may
  fail, with the fault-free outputs as extra design freedom (e.g. detectability that a single y_i lacks).
* ``gos`` — generalised observer scheme (Sec. 13.5.2, eqs. 13.56–13.61): residual
  group i uses every output except y_i (sensor faults), or is decoupled from u_i only (actuator
  faults); signature 1·1ᵀ − I, single-fault assumption.
* ``fault-subsets`` — the fault-subset scheme (Sec. 13.1.2, Example 13.1 / Table 13.1): one
  residual per subset S of faults decoupled together (and from d, if possible), built on the
  achievable signatures of ``fdi check`` (:mod:`fdi_cli.analysis.signatures`); the measured
  signature of every designed residual is checked against the predicted one.

Every bank is one state-space system [u; y] → r with ``groups`` (one group per observer) and
``signatures`` (fault → 0/1 per group) measured from the composition with the plant
(:func:`fdi_cli.model.internal.relative_transfer`, 1e-8), so the decision logic
(:mod:`fdi_cli.isolation.decision`) works on what the bank actually does. Residuals decoupled
from inputs (actuator schemes, fault subsets) are diagnostic observers realising a decoupling
parity vector v_s [H_o,s H_dec,s] = 0 (Ding 2008, Alg. 6.12 with Thm 5.7 / 5.12), computed on a
balanced, time-scaled copy of the plant (p = α p̂) and mapped back (A_g = α Ĝ).
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import outputs_and_additive_faults
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.internal import relative_transfer
from fdi_cli.model.options import expect_count, option_error
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, stack_outputs
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import Bool, F, List, Map, Num, Poles, Str

# ---- shared pieces -----------------------------------------------------------------------------

def additive_plant(plant):
    """The plant with its additive faults only (multiplicative ones are not part of the tables)."""
    return replace(plant, faults=tuple(f for f in plant.faults if f.additive))


def without_disturbances(plant):
    n, m = plant.n, plant.m
    return replace(plant, Ed=np.zeros((n, 0)), Fd=np.zeros((m, 0)), disturbances=())


def measured_signatures(plant, systems) -> tuple[dict, dict]:
    """fault → 0/1 per group (one system per group), and the relative transfers that decided it."""
    sig, rel = {}, {}
    for f in plant.additive_faults:
        vals = [relative_transfer(plant, g, "f", [f.column]) for g in systems]
        rel[f.name] = [float(v) for v in vals]
        sig[f.name] = tuple(int(v > defaults["sensitivity_rtol"]) for v in vals)
    return sig, rel


def _pure_sensor_rows(plant, cols):
    """Output indices if every column is a pure sensor fault (E = 0, F = unit vector), else None."""
    rows = []
    for c in cols:
        e, f = plant.Ef[:, c], plant.Ff[:, c]
        nz = np.flatnonzero(f)
        if np.any(e) or nz.size != 1:
            return None
        rows.append(int(nz[0]))
    return sorted(set(rows))


def output_observer(plant, rows, poles=None, method: str = "dos") -> tuple[SS, np.ndarray, str]:
    """Full-order observer driven by the outputs ``rows`` only (Ding 2008, Remark 13.7; eq. 13.54 in
    state space): [u; y] → r = V (y_S − C_S x̂ − D_S u). Gain by pole placement (``poles``, n values) or the
    Riccati gain with the plant's default filter weights (fdf.default_filter_weights, R restricted to
    the rows); requires (C_S, A) detectable. V = 1 for one output; for several (GOS, modified DOS) the group's
    residual whitening (fdf.observer_residual_whitening: e' = (A − L C_S) e + w − L v_S, r₀ = C_S e + v_S), so
    that outputs in other units change the group's residual only by an orthogonal factor."""
    from fdi_cli.design.observer_parity.fdf import (
        default_filter_weights,
        observer_residual_whitening,
        placed_or_riccati_gain,
    )

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    m = plant.m
    rows = list(rows)
    CS, DS = C[rows], D[rows]
    S = np.eye(m)[rows]
    names = [plant.outputs[i] for i in rows] if plant.outputs else rows
    dom = TimeDomain.of(plant.discrete, plant.ts)
    Q, R, decay = default_filter_weights(plant)
    L, how = placed_or_riccati_gain(A, CS, poles, dom.discrete, method, (Q, R[np.ix_(rows, rows)], decay),
                                    f"observer on outputs {names}; Ding 2008, Remark 13.7 needs (C_i, A) detectable")
    if not dom.is_stable(np.linalg.eigvals(A - L @ CS)):
        raise NumericsError(f"observer on outputs {rows} is not stable (poles "
                            f"{np.round(np.linalg.eigvals(A - L @ CS), 6).tolist()})")
    V = observer_residual_whitening(plant, A - L @ CS, np.eye(plant.n), L @ S, CS, S) if len(rows) > 1 else np.eye(1)
    gen = SS(A - L @ CS, np.hstack([B - L @ DS, L @ S]), -V @ CS, np.hstack([-V @ DS, V @ S]), dom.ts)
    return gen, L, how


class _Scaled:
    """Balanced, time-scaled copy (Â = T⁻¹AT/α, B̂ = T⁻¹B/α, Ĉ = SCT, D̂ = SD) for parity vectors."""

    def __init__(self, plant, extra):
        from fdi_cli.numerics.balancing import system_balance

        A, B, C, D = plant.A, plant.B, plant.C, plant.D
        n, m = plant.n, plant.m
        Ab, _, _, t = system_balance(A, np.hstack([B] + [e for e, _ in extra]), C)
        rho = float(np.max(np.abs(np.linalg.eigvals(Ab)))) if n else 1.0
        self.alpha = TimeDomain.of(plant.discrete, plant.ts).time_scale(rho if np.isfinite(rho) and rho > 0 else 1.0)
        nr = np.linalg.norm(C * t[None, :], axis=1)
        self.out = np.where(nr > 0, 1.0 / np.where(nr > 0, nr, 1.0), 1.0)
        self.t = t
        a = self.alpha
        self.A = Ab / a
        self.B = B / t[:, None] / a
        self.C = C * t[None, :] * self.out[:, None]
        self.D = D * self.out[:, None]
        self.n, self.m = n, m

    def ef(self, E, F):
        return E / self.t[:, None] / self.alpha, F * self.out[:, None]


def _toeplitz(A, E, C, F, s):
    from fdi_cli.numerics.parity import markov_toeplitz

    if E.shape[1] == 0:
        return np.zeros(((s + 1) * C.shape[0], 0))
    return markov_toeplitz(A, E, C, F, s)


def _colnormalise(M):
    if M.size == 0:
        return M
    nc = np.linalg.norm(M, axis=0)
    keep = nc > 1e-300
    return M[:, keep] / nc[keep]


def decoupled_residual(plant, Edec, Fdec, targets, method: str, poles_scaled=None, seed: int = 0,
                       rtol: float = 1e-9, max_order: int | None = None) -> dict:
    """One residual decoupled from the inputs (Edec, Fdec) and sensitive to the ``targets``
    [(name, E_col, F_col)] that can be seen (Ding 2008, Alg. 6.12: v_s [H_o,s H_dec,s] = 0, realised by
    Thm 5.7; continuous or discrete). The smallest order s is taken at which every target that is
    visible at the largest order searched (n, or ``max_order``) is seen; the parity vector is a seeded
    random combination of the parity-space basis (generic: sees every visible target).

    Returns dict(system=SS [u; y] → r (1 output), order, visible={name: bool}, parity_dim).
    """
    from fdi_cli.numerics.linalg import left_null_space
    from fdi_cli.numerics.parity import observability_matrix

    sc = _Scaled(plant, [(Edec, Fdec)] + [(e, f) for _, e, f in targets])
    Eh, Fh = sc.ef(Edec, Fdec)
    tg = [(nm, *sc.ef(e, f)) for nm, e, f in targets]
    smax = max_order if max_order is not None else plant.n + 1
    table = []

    def at(s):
        Ho = observability_matrix(sc.A, sc.C, s)
        Hd = _toeplitz(sc.A, Eh, sc.C, Fh, s)
        N = left_null_space(_colnormalise(np.hstack([Ho, Hd])), rtol)
        vis = {}
        for nm, e, f in tg:
            Hf = _toeplitz(sc.A, e, sc.C, f, s)
            nf = np.linalg.norm(Hf)
            vis[nm] = bool(N.shape[0] and nf > 0 and np.linalg.norm(N @ Hf) / nf > 1e-7)
        table.append({"s": s, "dim": int(N.shape[0]), "seen": [k for k, v in vis.items() if v]})
        return N, vis

    res = [at(s) for s in range(0, smax + 1)]
    best = res[-1][1]
    want = {k for k, v in best.items() if v}
    cands = [s for s, (N, vis) in enumerate(res) if N.shape[0] and {k for k, v in vis.items() if v} >= want]
    if not cands:
        raise MethodNotApplicable(method, "no residual decoupled from the selected inputs exists up to order "
                                  f"s = {smax} (Ding 2008, Thm 6.2: rank[G_dec] = m)")
    check_plant = replace(plant, Ef=Edec, Ff=Fdec, faults=()) if Edec.shape[1] else None
    rng = np.random.default_rng(seed)
    worst = None
    done = False
    for s in cands:
        N, _ = res[s]
        # candidates: the most accurate null vector (smallest singular value) first, then random combinations
        trials = [N[-1]] + [rng.standard_normal(N.shape[0]) @ N for _ in range(3)]
        for vh in trials:
            vh = vh / np.linalg.norm(vh)
            ok = True
            for nm, e, f in tg:
                if nm in want:
                    Hf = _toeplitz(sc.A, e, sc.C, f, s)
                    ok &= bool(np.linalg.norm(vh @ Hf) / np.linalg.norm(Hf) > 1e-8)
            if not ok:
                continue
            gen = _realise(plant, sc, vh, s, poles_scaled, method)
            dec = relative_transfer(check_plant, gen, "f") if check_plant is not None else 0.0
            if dec <= defaults["decoupling_rtol"]:
                done = True
                break
            worst = dec if worst is None else min(worst, dec)
        if done:
            break
        table.append({"s": s, "rejected": f"decoupling does not verify (relative {dec:.1e}): numerically "
                                          "spurious parity vector"})
    if not done:
        raise NumericsError(f"{method}: no parity vector of order ≤ {smax} verifies the decoupling (best relative "
                            f"transfer {worst:.1e}); the plant is too badly conditioned for this subset")
    return {"system": gen, "order": s, "visible": best, "parity_dim": int(N.shape[0]), "order_search": table}


def _realise(plant, sc, vh, s, poles_scaled, method):
    """Thm 5.7 realisation of the scaled parity vector v̂ (order s), mapped to real time."""
    from fdi_cli.design.observer_parity.observer_forms import companion_last_column, do_from_parity_vector

    m, ku = plant.m, plant.ku
    Sout = np.diag(sc.out)
    ts = TimeDomain.of(plant.discrete, plant.ts).ts
    a = sc.alpha  # 1 in discrete time (no time scaling): the mapping back below is then the identity
    if s == 0:
        return SS(np.zeros((0, 0)), np.zeros((0, ku + m)), np.zeros((1, 0)),
                  np.hstack([-(vh @ sc.D)[None], (vh @ Sout)[None]]), ts)
    if poles_scaled is None:
        # the default poles of each domain (deadbeat in discrete time), not a stability decision
        poles_scaled = (np.zeros(s) if plant.discrete else -(1.0 + 0.5 * np.arange(s) / max(s - 1, 1)))
    p = np.asarray(poles_scaled, complex)[:s]
    if p.size < s:
        raise MethodNotApplicable(method, f"the order-{s} observer needs {s} poles, got {p.size}")
    obs = do_from_parity_vector(sc.A, sc.B, sc.C, sc.D, vh, companion_last_column(p))
    return SS(a * obs.G, np.hstack([a * obs.H, a * obs.L @ Sout]), -obs.w, np.hstack([-obs.q, obs.v @ Sout]), ts)


def _finish(plant_full, plant_a, systems, groups, names, method, opts, matrices, checks, notes, warnings,
            decoupled=None):
    """Stack the group systems (block-diagonal), measure signatures on each group's own system,
    verify decoupling, assemble the DesignResult."""

    gen = stack_outputs(*systems)

    if not gen.is_stable():
        raise NumericsError(f"{method}: the bank is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    sig, rel = measured_signatures(plant_a, systems)
    checks["relative_fault_transfer"] = rel
    if decoupled:
        worst = 0.0
        for gi, (fcols, dcols) in decoupled.items():
            sub = systems[gi]
            for c in fcols:
                worst = max(worst, relative_transfer(plant_a, sub, "f", [c]))
            if dcols:
                worst = max(worst, relative_transfer(plant_a, sub, "d", dcols))
        checks["decoupling_relative_max"] = worst
        if worst > defaults["decoupling_rtol"]:
            raise NumericsError(f"{method}: a residual does not decouple what it should (relative transfer "
                                f"{worst:.2e} > {defaults['decoupling_rtol']:g})")
    from fdi_cli.isolation.decision import SignatureTable, indistinguishable, isolable_faults, logic_in_words

    gnames = tuple("r[" + ",".join(str(i + 1) for i in g) + "]" if len(g) > 1 else names[g[0]] for g in groups)
    table = SignatureTable.from_signatures(sig, gnames)
    iso = isolable_faults(table)
    checks["signature_table"] = table.to_dict()
    checks["isolable_single_fault"] = iso
    checks["decision_logic"] = logic_in_words(table)
    amb = indistinguishable(table)
    if amb:
        notes.append("not distinguishable by this bank (single-fault hypotheses): "
                     + "; ".join(" = ".join("+".join(h) for h in cls) for cls in amb))
    skipped = [f.name for f in plant_full.faults if not f.additive]
    if skipped:
        warnings.append(f"multiplicative faults {skipped} are not in the signature table (additive faults only)")
    rg = ResidualGenerator(gen, method, opts, tuple(names), matrices, groups=tuple(tuple(g) for g in groups),
                           signatures=sig)
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


def _kind(plant, opts, method):
    kinds = {f.kind for f in plant.additive_faults}
    want = opts.get("faults", "auto")
    if want == "auto":
        want = "sensor" if "sensor" in kinds else ("actuator" if "actuator" in kinds else None)
    if want is None:
        raise MethodNotApplicable(method, "no sensor or actuator faults declared (the DOS/GOS isolate sensor or "
                                  "actuator faults, Ding 2008, Sec. 13.5)")
    return want


def _actuator_bank(plant, opts, method, dedicated: bool):
    """Residual i decoupled from u_j, j ≠ i (DOS) or from u_i (GOS)."""
    pa = additive_plant(plant)
    ku = plant.ku
    if ku < 2 and dedicated:
        # one input: the DOS is one fault detection residual
        pass
    act = [f for f in pa.faults if f.kind == "actuator"]
    by_input = sorted({plant.inputs.index(f.target) if f.target in plant.inputs else None for f in act} - {None})
    if not by_input:
        raise MethodNotApplicable(method, "no actuator faults with a known input")
    systems, groups, names, dec, orders = [], [], [], {}, []
    targets = [(f.name, pa.Ef[:, [f.column]], pa.Ff[:, [f.column]]) for f in pa.faults]
    for k, i in enumerate(by_input):
        cols = [j for j in range(ku) if j != i] if dedicated else [i]
        if not cols:
            E, Fm = np.zeros((plant.n, 0)), np.zeros((plant.m, 0))
        else:
            E, Fm = plant.B[:, cols], plant.D[:, cols]
        out = decoupled_residual(pa, E, Fm, targets, method, seed=opts.get("seed", 0) + k)
        systems.append(out["system"])
        groups.append((k,))
        names.append(f"r{k + 1}")
        orders.append(out["order"])
        dfaults = [f.column for f in act if f.target in [plant.inputs[j] for j in cols]]
        dec[k] = (dfaults, [])
    checks = {"scheme": ("DOS" if dedicated else "GOS") + " (actuator faults)", "orders": orders,
              "inputs": [plant.inputs[i] for i in by_input]}
    notes = [f"residual r{k + 1} is decoupled from the inputs "
             f"{[plant.inputs[j] for j in range(ku) if (j != i) == dedicated]} (treated as unknown inputs)"
             for k, i in enumerate(by_input)]
    return _finish(plant, pa, systems, groups, names, method, opts, {}, checks, notes, [], dec)


def _sensor_bank(plant, opts, method, dedicated: bool, healthy=()):
    """One output observer per sensor i (Remark 13.7): on y_i (DOS), on every output but y_i (GOS), or on
    y_i and the fault-free outputs ``healthy`` (modified DOS, Remark 13.8; then only the other sensors
    get an observer)."""
    pa = additive_plant(plant)
    m = plant.m
    if not dedicated and m < 2:
        raise MethodNotApplicable(method, "the GOS needs m ≥ 2 outputs (each observer omits one, Ding 2008, eq. 13.60)")
    observed = [i for i in range(m) if i not in healthy]
    used_rows = {i: sorted([i, *healthy]) if dedicated else [j for j in range(m) if j != i] for i in observed}
    systems, groups, names, Ls, hows = [], [], [], {}, []
    row = 0
    expect_count(opts, "poles", plant.n, "the order n of every output observer")
    for k, i in enumerate(observed):
        rows = used_rows[i]
        gen_i, L, how = output_observer(plant, rows, opts.get("poles"), method)
        systems.append(gen_i)
        groups.append(tuple(range(row, row + len(rows))))
        for j in rows:
            names.append(f"r{k + 1}_{plant.outputs[j]}" if plant.outputs else f"r{k + 1}_{j + 1}")
        row += len(rows)
        Ls[f"L_{k + 1}"] = L
        hows.append(how)
    checks = {"scheme": ("DOS" if dedicated else "GOS") + (" modified" if healthy else "") + " (sensor faults)",
              "gain": hows[0],
              "observer_eigenvalues": {f"observer_{i + 1}": [[float(z.real), float(z.imag)] for z in
                                                              np.linalg.eigvals(s.A)] for i, s in enumerate(systems)}}
    sens = [f for f in pa.faults if f.kind == "sensor"]
    notes = []
    if healthy:
        hn = [plant.outputs[j] for j in healthy]
        checks["fault_free_outputs"] = hn
        notes.append(f"observer i uses y_i, the fault-free outputs {hn} and u (Ding 2008, Remark 13.8): sensor fault "
                     "f_i can affect group i only; a fault on a fault-free output would reach every group")
    elif dedicated:
        notes.append("observer i uses y_i and u only (Ding 2008, eq. 13.54): sensor fault f_i can affect r_i only")
    else:
        notes.append("observer i uses every output except y_i (Ding 2008, eq. 13.60): a single sensor fault f_i "
                     "fires every group except group i; two simultaneous faults fire all (eqs. 13.57–13.58)")
    dec = {}
    for gi, i in enumerate(observed):
        cols = [f.column for f in sens if f.target in plant.outputs and plant.outputs.index(f.target) not in
                used_rows[i]]
        dec[gi] = (cols, [])
    return _finish(plant, pa, systems, groups, names, method, opts, Ls, checks, notes, [], dec)


def design_dos(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.5.1 (DOS, eqs. 13.52–13.55, Remark 13.7) for sensor or actuator faults."""
    kind = _kind(plant, opts, "dos")
    return _sensor_bank(plant, opts, "dos", True) if kind == "sensor" else _actuator_bank(plant, opts, "dos", True)


def design_gos(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.5.2 (GOS, eqs. 13.56–13.61) for sensor or actuator faults."""
    kind = _kind(plant, opts, "gos")
    return _sensor_bank(plant, opts, "gos", False) if kind == "sensor" else _actuator_bank(plant, opts, "gos", False)


def design_dos_modified(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.5.1, Remark 13.8 (modified DOS): when only some sensors can fail,
    observer i is driven by y_i, the fault-free outputs and u, r_i = F_i(u, y_i, y_{k_f+1}, …, y_m); the
    fault-free outputs are option ``fault_free`` (default: the outputs without a declared sensor fault)."""
    method = "dos-modified"
    outs = list(plant.outputs)
    sens = [f for f in plant.faults if f.additive and f.kind == "sensor" and f.target in outs]
    if not sens:
        raise MethodNotApplicable(method, "no sensor faults declared (the modified DOS isolates sensor faults, "
                                  "Ding 2008, Remark 13.8)")
    free = _fault_free_outputs(plant, opts)
    unknown = [o for o in free if o not in outs]
    if unknown:
        raise option_error(opts, "fault_free", f"names unknown outputs {unknown}; outputs: {outs}")
    why = _fault_free_defect(plant, free)
    if why is not None:
        raise MethodNotApplicable(method, why)
    return _sensor_bank(plant, opts, method, True, healthy=sorted(outs.index(o) for o in free))


# ---- fault-subset scheme ---------------------------------------------------------------------------

def default_subset_size(sig, names_f, q: int) -> int:
    """The largest subset size that leaves a residual sensitive to the other faults: with
    r_f = rank[G_d G_f] − rank G_d (the fault directions beyond d; the residual dimension of S = all
    faults is m − rank[G_d G_f]), a residual decoupled from r_f − 1 generic faults still sees the rest,
    one decoupled from r_f sees none. So min(r_f − 1, k_f − 1), at least 0; q − 1 (q = m − rank G_d)
    when the full set was not enumerated."""
    k = len(names_f)
    full = next((s for s in sig.subsets if len(s["decoupled"]) == k), None)
    r_f = q - full["residual_dim"] if full is not None else q
    return max(min(r_f - 1, k - 1), 0)


def _subset_working_plant(pa, opts: dict, method: str, notes: list):
    """The plant the subsets are decoupled on (option ``decouple_disturbances``: with d, or without when asked
    or when G_yd has rank m) and its achievable signatures. Returns (working plant, signatures)."""
    from fdi_cli.analysis.channels import ScaledPlant
    from fdi_cli.analysis.signatures import fault_signatures

    dd = opts.get("decouple_disturbances", "auto")
    work = pa
    if dd in ("no", False) or pa.kd == 0:
        work = without_disturbances(pa)
    sig = fault_signatures(ScaledPlant(work))
    if dd == "auto" and pa.kd and sig.residual_space_dim <= 0:
        notes.append(f"G_yd has rank {sig.rank_Gd} = m: d cannot be decoupled; residuals are decoupled from faults "
                     "only (d reaches every residual)")
        work = without_disturbances(pa)
        sig = fault_signatures(ScaledPlant(work))
    elif dd in ("yes", True) and pa.kd and sig.residual_space_dim <= 0:
        raise MethodNotApplicable(method, f"d cannot be decoupled: rank G_yd = {sig.rank_Gd} = m (Ding 2008, Thm 6.2)")
    if sig.residual_space_dim <= 0:
        raise MethodNotApplicable(method, "no residual exists (m − rank G_yd = 0)")
    return work, sig


def _chosen_subsets(sig, names_f, size: int, unique: bool, method: str, notes: list) -> list:
    """The fault subsets of ``size`` with a sensitive residual, in the order of Table 13.1 (the sensitive sets in
    colexicographic order), one per signature if ``unique``. Returns [(subset indices, signature)]."""
    k = len(names_f)
    by_set = {tuple(s["decoupled"]): s for s in sig.subsets}
    subsets = sorted(itertools.combinations(range(k), size),
                     key=lambda c: tuple(sorted((j for j in range(k) if j not in c), reverse=True)))
    chosen = []
    for c in subsets:
        info = by_set.get(tuple(names_f[j] for j in c))
        if info and info["residual_exists"] and info["signature"] and "1" in info["signature"]:
            chosen.append((c, info["signature"]))
    if not chosen:
        raise MethodNotApplicable(method, f"no fault subset of size {size} leaves a sensitive residual "
                                  "(achievable signatures, Ding 2008, Sec. 13.1.2)")
    if unique:
        seen, uniq = set(), []
        for c, s in chosen:
            if s not in seen:
                seen.add(s)
                uniq.append((c, s))
        if len(uniq) < len(chosen):
            notes.append(f"{len(chosen) - len(uniq)} subset(s) give a signature already present and were dropped")
        chosen = uniq
    return chosen


def _subset_residual(work, c, use_d: bool, method: str, seed: int) -> dict:
    """One residual decoupled from the faults ``c`` (and d if ``use_d``), sensitive to the others: an observer on
    the other outputs when the subset is pure sensor faults, otherwise a decoupled parity residual."""
    cols = [work.faults[j].column for j in c]
    E = np.hstack([work.Ed, work.Ef[:, cols]]) if use_d else work.Ef[:, cols]
    Fm = np.hstack([work.Fd, work.Ff[:, cols]]) if use_d else work.Ff[:, cols]
    targets = [(f.name, work.Ef[:, [f.column]], work.Ff[:, [f.column]]) for j, f in enumerate(work.faults)
               if j not in c]
    sens_rows = _pure_sensor_rows(work, cols)
    if not use_d and sens_rows is not None and len(sens_rows) < work.m:
        # decoupling pure sensor faults = not using those outputs (exact, well conditioned)
        keep = [j for j in range(work.m) if j not in sens_rows]
        g_i = output_observer(work, keep, None, method)[0]
        return {"system": g_i, "order": g_i.n}
    return decoupled_residual(work, E, Fm, targets, method, seed=seed)


def design_fault_subsets(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.1.2 and Example 13.1: one residual per fault subset decoupled together.

    The subsets are those of size ``size`` (default :func:`default_subset_size`: r_f − 1 with
    r_f = rank[G_d G_f] − rank G_d, capped at k_f − 1) for which the achievable-signature
    analysis (:func:`fdi_cli.analysis.signatures.fault_signatures`) says a residual exists and is
    sensitive to some fault; ordered as in Table 13.1. Each residual's measured signature must equal
    the predicted one.
    """
    method = "fault-subsets"
    pa = additive_plant(plant)
    if not pa.faults:
        raise MethodNotApplicable(method, "no additive faults declared")
    notes, warnings = [], []
    work, sig = _subset_working_plant(pa, opts, method, notes)
    q = sig.residual_space_dim
    names_f = [f.name for f in work.faults]
    size = opts.get("size")
    size = int(size) if size is not None else default_subset_size(sig, names_f, q)
    chosen = _chosen_subsets(sig, names_f, size, opts.get("unique", True), method, notes)
    use_d = work.kd > 0
    systems, groups, names, dec, orders, predicted = [], [], [], {}, [], {}
    row0 = 0
    for i, (c, s) in enumerate(chosen):
        out = _subset_residual(work, c, use_d, method, int(opts.get("seed", 0)) + i)
        systems.append(out["system"])
        nr = out["system"].n_outputs
        groups.append(tuple(range(row0, row0 + nr)))
        names.extend([f"r{i + 1}"] if nr == 1 else [f"r{i + 1}_{j + 1}" for j in range(nr)])
        row0 += nr
        orders.append(out["order"])
        dec[i] = ([work.faults[j].column for j in c], list(range(work.kd)) if use_d else [])
        predicted[f"r{i + 1}"] = {"decoupled": [names_f[j] for j in c], "signature": s}
    checks = {"scheme": "fault subsets", "subset_size": size, "residual_space_dim": q, "rank_Gd": sig.rank_Gd,
              "disturbances_decoupled": use_d, "orders": orders, "predicted": predicted,
              "signature_margins": sig.margins}
    res = _finish(plant, pa, systems, groups, names, method, opts, {}, checks, notes, warnings, dec)
    # measured vs predicted
    bad = []
    for i, (_, s) in enumerate(chosen):
        got = "".join(str(res.generator.signatures[f.name][i]) for f in work.faults)
        if got != s:
            bad.append(f"r{i + 1}: predicted {s}, measured {got}")
    if bad:
        raise NumericsError("fault-subsets: residual signatures differ from the achievable signatures: " + "; ".join(bad))
    if not use_d and pa.kd:
        res.warnings.append("the disturbances are not decoupled: they reach every residual (thresholds must cover them)")
    return res



# ---- registry -------------------------------------------------------------------------------------

BANK_OPTIONS = Map({
    "faults": F(Str(enum=["auto", "sensor", "actuator"],
                    doc="which faults the bank isolates: sensor (one observer per output) or actuator (one "
                        "residual per input, decoupled from the other inputs); auto: sensor if any sensor fault"),
                default="auto"),
    "poles": F(Poles("observer poles (n values) of every output observer (Example 13.6: [-6, -8]); default: "
                     "Riccati gain with the default filter weights (as fdf)")),
    "seed": F(Num(integer=True, minimum=0, doc="seed of the parity-vector combination (actuator schemes)"), default=0),
})

MODIFIED_DOS_OPTIONS = Map({
    "fault_free": F(List(Str(), doc="outputs assumed fault-free, used by every observer (default: the outputs "
                                    "without a declared sensor fault)")),
    "poles": BANK_OPTIONS.fields["poles"],
})

SUBSET_OPTIONS = Map({
    "size": F(Num(integer=True, minimum=0, doc="number of faults decoupled by each residual (default r_f − 1, "
                                               "r_f = rank[G_yd G_yf] − rank G_yd, at most k_f − 1)")),
    "decouple_disturbances": F(Str(enum=["auto", "yes", "no"],
                                   doc="decouple d as well (auto: when rank G_yd < m)"), default="auto"),
    "unique": F(Bool("drop residuals whose signature repeats an earlier one"), default=True),
    "seed": F(Num(integer=True, minimum=0, doc="seed of the parity-vector combinations"), default=0),
})


def _bank_applies(plant) -> str | None:
    if plant.m == 0:
        return "the plant has no outputs"
    kinds = {f.kind for f in plant.faults if f.additive}
    if not kinds & {"sensor", "actuator"}:
        return "no sensor or actuator faults declared (Ding 2008, Sec. 13.5)"
    return None


def _gos_applies(plant) -> str | None:
    r = _bank_applies(plant)
    if r:
        return r
    kinds = {f.kind for f in plant.faults if f.additive}
    if "sensor" in kinds and plant.m < 2:
        return "the GOS needs m ≥ 2 outputs"
    return None


def _fault_free_outputs(plant, opts: dict) -> list[str]:
    """The modified DOS's fault-free outputs: option ``fault_free``, else the outputs without a sensor fault."""
    free = opts.get("fault_free")
    if free is None:
        sens = {f.target for f in plant.faults if f.additive and f.kind == "sensor"}
        free = [o for o in plant.outputs if o not in sens]
    return list(free)


def _fault_free_defect(plant, free: list[str]) -> str | None:
    """Remark 13.8 needs a fault-free output and a sensor that may fail: None, or the missing one."""
    if not free:
        return "every output may fail: no fault-free output to add, the modified DOS is the DOS (Ding 2008, Remark 13.8)"
    if len(free) == len(plant.outputs):
        return "every output is declared fault-free: no sensor left to isolate"
    return None


def _dos_modified_needs(plant, opts: dict) -> str | None:
    """The fault-free outputs (option ``fault_free``) of Remark 13.8, checked before designing."""
    free = _fault_free_outputs(plant, opts)
    return _fault_free_defect(plant, free) if set(free) <= set(plant.outputs) else None


def _dos_modified_applies(plant) -> str | None:
    if plant.m < 2:
        return "the modified DOS needs m ≥ 2 outputs (one to isolate, one fault-free)"
    targets = {f.target for f in plant.faults if f.additive and f.kind == "sensor"}
    if not targets:
        return "no sensor faults declared (Ding 2008, Remark 13.8)"
    return None


METHODS = [
    Method("dos", "Ding 2008, Sec. 13.5.1", "dedicated observer scheme: one observer per sensor (or one input-"
           "decoupled residual per actuator); signature table I", BANK_OPTIONS,
           "sensor faults: (C_i, A) detectable for every output i; actuator faults: residual i decoupled from u_j, "
           "j ≠ i (Thm 6.2)", _bank_applies, design_dos, priority=1),
    Method("gos", "Ding 2008, Sec. 13.5.2", "generalised observer scheme: observer i omits sensor i (or is "
           "decoupled from u_i); signature table 1·1ᵀ − I", BANK_OPTIONS,
           "sensor faults: m ≥ 2 and (C̄_i, A) detectable; actuator faults: decoupling from u_i exists",
           _gos_applies, design_gos, priority=1),
    Method("dos-modified", "Ding 2008, Sec. 13.5.1 (Remark 13.8)", "modified dedicated observer scheme: observer "
           "i uses y_i and the fault-free outputs; signature table I on the sensors that may fail",
           MODIFIED_DOS_OPTIONS, "at least one fault-free output; (C_S, A) detectable for S = {i} ∪ fault-free",
           _dos_modified_applies, design_dos_modified, needs=_dos_modified_needs),
    Method("fault-subsets", "Ding 2008, Sec. 13.1.2 (Example 13.1)", "bank of residuals each decoupled from a "
           "fault subset (and d), built on the achievable signatures", SUBSET_OPTIONS,
           "a residual decoupled from the subset (and d) exists: rank[G_yd G_yS] < m (Thm 6.2)",
           outputs_and_additive_faults, design_fault_subsets, priority=1),
]
