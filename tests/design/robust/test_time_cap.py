"""The wall-clock safety cap time_limit of refmodel-polytopic holds inside LMI solves (fdi_cli.design.robust.budget,
fdi_cli.numerics.deadline): a refinement solve cut by it ends the refinement with the best verified certificate so
far (which still holds, checked here by composing the exported generator with every vertex plant ourselves), and a
design cut before any certificate is refused by name."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import random_polytopic_plant

import fdi_cli.design.robust.refinement as R
import fdi_cli.design.robust.refmodel as RM
import fdi_cli.numerics.sdp as sdp
from fdi_cli.design.registry import get_method
from fdi_cli.errors import TimeLimitError
from fdi_cli.numerics.deadline import Deadline
from fdi_cli.numerics.norms import hinf_norm
from fdi_cli.numerics.statespace import SS


class ArmedDeadline(Deadline):
    """The design's deadline, which never passes itself; the deadlines of the refinement's solves (``earlier``, see
    budget.solve_deadline) pass at their ``checks``-th query after ``armed`` is set (deterministic: no clock)."""

    def __init__(self, checks: int):
        super().__init__(time.monotonic() + 3600.0)
        self.armed, self.checks, self.calls = False, checks, 0

    def earlier(self, seconds: float) -> Deadline:
        return _RefinementDeadline(self)


class _RefinementDeadline(Deadline):
    def __init__(self, design: ArmedDeadline):
        super().__init__(design.at, design.measured)
        self.design = design

    def passed(self) -> bool:
        d = self.design
        if not d.armed:
            return False
        d.calls += 1
        return d.calls >= d.checks


def _composed(vertex, generators) -> SS:
    """[u; d; f] → Σ ± r_j: the generators ([u; y] → r, with their signs) driven by the vertex plant, composed here
    from the raw matrices (x, then each generator's state)."""
    A, B, C, D = vertex.A, vertex.B, vertex.C, vertex.D
    Bw = np.hstack([B, vertex.Ed, vertex.Ef])
    Dw = np.hstack([D, vertex.Fd, vertex.Ff])
    ku, n = B.shape[1], A.shape[0]
    Bu_w = np.hstack([np.eye(ku), np.zeros((ku, Bw.shape[1] - ku))])  # u as a part of w
    blocks_A, rows_B, cols_C, Dt = [A], [Bw], [], 0
    for sign, g in generators:
        Gu, Gy = g.B[:, :ku], g.B[:, ku:]
        Hu, Hy = g.D[:, :ku], g.D[:, ku:]
        blocks_A.append((Gy @ C, g.A))
        rows_B.append(Gu @ Bu_w + Gy @ Dw)
        cols_C.append((sign * Hy @ C, sign * g.C))
        Dt = Dt + sign * (Hu @ Bu_w + Hy @ Dw)
    sizes = [n] + [g.A.shape[0] for _, g in generators]
    N = sum(sizes)
    Ac, Cc = np.zeros((N, N)), np.zeros((generators[0][1].C.shape[0], N))
    Ac[:n, :n] = A
    o = n
    for (coupling, Ag), (cx, cg), k in zip(blocks_A[1:], cols_C, sizes[1:]):
        Ac[o:o + k, :n], Ac[o:o + k, o:o + k] = coupling, Ag
        Cc[:, :n] += cx
        Cc[:, o:o + k] = cg
        o += k
    return SS(Ac, np.vstack(rows_B), Cc, Dt)


def _check_vertices(plant, U, res):
    """At every vertex plant: the exported generator's loop is stable, its d → r gain ≤ certified_gamma_dr and
    ‖r_ref − r‖∞ over [u; d; f] ≤ γ_ref, both (1 + 1e-6) (the certificates are lower-bounded by these gains)."""
    from fdi_cli.design.optimal.unified import fdf_generator

    gen = res.generator.system
    ref = fdf_generator(plant, res.checks["L_opt"], res.checks["V_opt"])
    gdr, gref = res.checks["certified_gamma_dr"], res.checks["gamma_ref"]
    assert gdr is not None and np.isfinite(gdr) and np.isfinite(gref)
    ku, kd = plant.B.shape[1], plant.Ed.shape[1]
    for v in U.vertex_plants(plant):
        diff = _composed(v, [(1.0, ref), (-1.0, gen)])
        alone = _composed(v, [(1.0, gen)])
        assert np.max(np.linalg.eigvals(alone.A).real) < 0
        dr = SS(alone.A, alone.B[:, ku:ku + kd], alone.C, alone.D[:, ku:ku + kd])
        assert hinf_norm(dr) <= gdr * (1 + 1e-6)
        assert hinf_norm(diff) <= gref * (1 + 1e-6)


def test_a_refinement_solve_cut_by_the_cap_keeps_the_verified_block_diagonal_certificate(monkeypatch):
    """The cap passes inside the first refinement solve (after two of its interior-point iterations): that solve
    ends with status TimeLimit, no further refinement solve is begun, the book's block-diagonal certificate (verified
    when it was solved) is the design's γ, the cap is reported, and the certificates after the refinement (which
    the refinement's earlier deadline left their time) hold at every vertex."""
    plant, U = random_polytopic_plant(4, n=3, nv=3)
    design = ArmedDeadline(checks=3)
    monkeypatch.setattr(RM, "deadline_of", lambda opts: design)
    blockdiag = R._synth_blockdiag

    def armed_after(ctx):
        out = blockdiag(ctx)
        design.armed = True
        return out

    monkeypatch.setattr(R, "_synth_blockdiag", armed_after)
    statuses = []
    real = sdp.solve_blocks

    def spy(*a, **k):
        sol = real(*a, **k)
        statuses.append((sol.status, design.armed))
        return sol

    monkeypatch.setattr(sdp, "solve_blocks", spy)
    res = get_method("refmodel-polytopic").design(plant, {})
    cut = [s for s, armed in statuses if armed and s == "TimeLimit"]
    assert len(cut) >= 1 and [s for s, armed in statuses if armed][0] == "TimeLimit"
    assert res.checks["time_limit_reached"] is True and any("safety cap" in w for w in res.warnings)
    assert res.checks["refinement_solves"] == 1  # the cut analysis; nothing begun after it
    assert res.checks["gamma_ref_lmi"] == res.checks["gamma_blockdiag_lmi"]
    assert res.checks["gamma_ref"] <= res.checks["gamma_ref_lmi"]
    _check_vertices(plant, U, res)


def test_a_cap_spent_before_any_certificate_refuses_by_name_without_an_iteration(monkeypatch):
    """time_limit far below one LMI solve: the block-diagonal LMI (the first) ends before its first interior-point
    iteration and the design is refused with TimeLimitError (exit 3) naming the cap, the LMI it cut and its size,
    and what would help."""
    plant, _ = random_polytopic_plant(4, n=3, nv=3)
    statuses = []
    real = sdp.solve_blocks

    def spy(*a, **k):
        sol = real(*a, **k)
        if k.get("deadline") is not None:  # the design's LMIs (the quadratic stability check before them has none)
            statuses.append((sol.status, sol.iterations))
        return sol

    monkeypatch.setattr(sdp, "solve_blocks", spy)
    with pytest.raises(TimeLimitError) as exc:
        get_method("refmodel-polytopic").design(plant, {"time_limit": 1e-9})
    assert all(s == ("TimeLimit", 0) for s in statuses)  # (or not begun at all)
    msg = str(exc.value)
    for part in ("time_limit = 1e-09 s", "within the wall-clock safety cap", "It cut the block-diagonal LMI",
                 "rows in", "unknowns", "A larger time_limit", "a smaller polytope", "multi-model route"):
        assert part in msg, part
    assert exc.value.exit_code == 3


@pytest.mark.slow
def test_the_cap_holds_on_a_medium_polytope():
    """n = 10 with 7 vertices (seed 3 of bench/lmi_uncertain.py --part2; uncut, the design runs 18 s CPU and its
    analysis LMIs take 3–5 s CPU each): at time_limit = 8 s it ends with a certificate or a refusal naming the cap
    within the cap plus one interior-point iteration of its largest LMI (bounded by 2 s on a loaded machine) and the
    non-LMI tail (vertex gains, collapse check: bounded by 2 s)."""
    plant, U = random_polytopic_plant(503, n=10, nv=7)
    cap = 8.0
    t0 = time.monotonic()
    try:
        res = get_method("refmodel-polytopic").design(plant, {"time_limit": cap})
    except TimeLimitError as exc:
        assert "time_limit = 8 s" in str(exc)
        res = None
    elapsed = time.monotonic() - t0
    assert elapsed <= cap + 4.0, elapsed
    if res is not None and res.checks["certified_gamma_dr"] is not None:
        _check_vertices(plant, U, res)


def test_a_slow_reference_is_explained_by_its_mirrored_invariant_zero():
    """Seed 8 of bench/lmi_uncertain.py --part2 (n = 10, 4 vertices; its LMIs stop with numerical errors): the nominal
    unified reference observer decays at 0.0167 against the plant's 0.416, because (A, E_d, C, F_d) has the zeros
    0.0167 ± 2.878j (computed here from the Rosenbrock pencil) and the unified solution places poles at their
    mirror images; the refusal's explanation names that zero and the option that moves the pole."""
    import scipy.linalg as sla

    from fdi_cli.design.common import reference_model
    from fdi_cli.design.robust.refinement import _mirrored_zero

    plant, _ = random_polytopic_plant(508, n=10, nv=4)
    L, _, _ = reference_model(plant, {})
    n, k = plant.n, plant.Ed.shape[1]
    M = np.block([[plant.A, plant.Ed], [plant.C, plant.Fd]])
    N = np.block([[np.eye(n), np.zeros((n, k))], [np.zeros((plant.C.shape[0], n + k))]])
    z = sla.eigvals(M, N)
    z = z[np.isfinite(z)]
    bad = z[z.real > 0]
    assert bad.size == 2 and np.allclose(sorted(bad.imag), [-2.8781, 2.8781], atol=1e-3)
    poles = np.linalg.eigvals(plant.A - L @ plant.C)
    assert min(abs(poles - (-np.conj(bad[0])))) <= 1e-6 * abs(bad[0])  # the mirror image is a reference pole
    assert -max(poles.real) == pytest.approx(bad[0].real, rel=1e-6)  # and the slowest one
    msg = _mirrored_zero(plant, L, plant.A)
    assert "mirror image of the invariant zero 0.0167" in msg and "reference: unified_general" in msg
    assert _mirrored_zero(plant, L, plant.A + 0.41 * np.eye(n)) == ""  # a loop slower than the reference: none given
