"""Ch. 6 unknown-input residual generators: ``uifdf-geometric`` (Ding 2008, Alg. 6.6–6.8) and
``uido-gefang`` (Ding 2008, Thm 6.10 / Alg. 6.9).

* Ex 6.4 (LIP100, E_d = B): L_max of Alg. 6.6 as printed (digest: VERIFIED to 4 digits), dim S* = 3,
  full-order UIFDF exactly decoupled, sensor faults visible, f_A (= d direction) invisible;
* Ex 6.5 (LIP100): s = 1, G = −1, T ∝ e1ᵀ, L = [92.2308, 0, −179.85], v = 46.1154 (w = 0.5),
  X_1 = [−5.8799, 0, 11.4657], c(−1) = 15.6859 (digest: VERIFIED);
* seeded random plants where Thm 6.2 holds (n = 2..30, half with n ≥ 15 and m − k_d ≤ 2): R_d ≤ 1e-8 R_f
  on a frequency grid, R_u ≈ 0 (relative_transfer ≤ 1e-9 and an independent composition), generator
  stable with the requested poles, every Thm-6.2-decouplable fault seen (checks of test_design_uio).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant
from observer_plants import design, lip100
from test_design_uio import check_decoupled

from fdi_cli.analysis.decoupling import puidp
from fdi_cli.errors import MethodNotApplicable, SpecError


def _poles_arg(poles):
    return [str(complex(z)) if abs(z.imag) > 0 else float(z.real) for z in poles]


# ---- book examples ---------------------------------------------------------------------------

def test_ex_6_4_lip100_geometric_full_order():
    pl = lip100()
    res = design("uifdf-geometric", pl)
    M, c = res.generator.matrices, res.checks
    want = np.array([[0, 0, -1.95], [0, 0, -13.7429], [0, 0.7131, 0.2470], [0, 0.0519, 0.0180]])
    assert np.allclose(M["L_max"], want, atol=2.5e-4)
    assert c["dim_S"] == 3 and c["residual_order"] == 3 and c["dfree_outputs"] == 2
    ev = np.sort(np.linalg.eigvals(pl.A - M["L_max"] @ pl.C).real)
    assert np.allclose(ev, [-3.266, -2.049, 0.0, 3.017], atol=2e-3)
    assert res.generator.order == 4 and res.generator.system.is_stable()
    fr = c["fault_relative_transfer"]
    assert fr["f_A"] < 1e-12 and min(fr["f_S1"], fr["f_S2"], fr["f_S3"]) > 0.1
    assert c["Rd_relative"] < 1e-12 and c["known_input_decoupling"] < 1e-12
    check_decoupled(pl, res.generator.system, np.random.default_rng(64))
    # the full-order FDF structure with requested poles (3 residual-block + 1 complementary)
    res = design("uifdf-geometric", pl, poles=[-5, -6, -7], poles_complement=[-8])
    assert np.allclose(np.sort(res.generator.system.poles().real), [-8, -7, -6, -5], atol=1e-8)
    check_decoupled(pl, res.generator.system, np.random.default_rng(65))
    red = design("uifdf-geometric", pl, form="reduced", poles=[-1, -2, -3])
    assert red.generator.order == 3
    # the wrong number of poles is bad input (exit 2 at the option), not an inapplicable method
    for bad in ({"poles": [-1, -2]}, {"poles": [-5, -6, -7], "poles_complement": [-8, -9]}):
        with pytest.raises(SpecError, match=r"options\.poles(_complement)?: expected \d+ values") as exc:
            design("uifdf-geometric", pl, **bad)
        assert exc.value.exit_code == 2
    check_decoupled(pl, red.generator.system, np.random.default_rng(66))


def test_ex_6_5_lip100_gefang():
    res = design("uido-gefang", lip100(), pole=-1, order="min")
    M, c = res.generator.matrices, res.checks
    assert c["order_s"] == 1 and np.allclose(M["G"], [[-1.0]])
    k = 92.2308 / M["T"][0, 0]
    assert np.allclose(k * M["T"], [[92.2308, 0, 0, 0]], atol=1e-8)
    assert np.allclose(k * M["L"], [[92.2308, 0, -179.850]], atol=2e-3)
    assert 0.5 * k * M["v"][0, 0] == pytest.approx(46.1154, rel=1e-6)
    assert np.allclose(k * M["X"], [[-5.8799, 0, 11.4657]], atol=2e-4)
    assert c["c_of_q"] == pytest.approx(15.6859, abs=1e-4)
    assert c["Rd_relative"] < 1e-12 and c["known_input_decoupling"] < 1e-12
    # default 'auto': the smallest order seeing every decouplable fault (f_S1..f_S3)
    res = design("uido-gefang", lip100(), pole=-1)
    fr = res.checks["fault_relative_transfer"]
    assert res.checks["order_s"] == 2 and min(fr["f_S1"], fr["f_S2"], fr["f_S3"]) > 1e-3
    check_decoupled(lip100(), res.generator.system, np.random.default_rng(67))


def test_not_applicable_names_condition():
    rng = np.random.default_rng(5)
    pl = random_plant(rng, n=3, m=2, kd=2, kf=2)  # k_d = m: rank G_yd = m, no decoupling
    for name in ("uifdf-geometric", "uido-gefang"):
        with pytest.raises(MethodNotApplicable, match="Thm 6.2|decoupling"):
            design(name, pl)


# ---- random plants ---------------------------------------------------------------------------

def _random_case(rng, big: bool):
    while True:
        if big:
            m = int(rng.integers(2, 5))
            kd = max(m - int(rng.integers(1, 3)), 1)
            n = int(rng.integers(15, 31))
        else:
            m = int(rng.integers(2, 6))
            kd = int(rng.integers(1, m))
            n = int(rng.integers(2, 9))
        dom = "discrete" if rng.random() < 0.4 else "continuous"
        pl = random_plant(rng, n=n, m=m, ku=int(rng.integers(1, 3)), kd=kd, kf=3, domain=dom,
                          feedthrough=bool(rng.random() < 0.4))
        if puidp(pl)["solvable"]:
            return pl


def _requested(pl, A_block, generic: bool):
    """Generic distinct poles for small blocks; for large single/double-output blocks (where any
    far-moving placement is ill-conditioned) the open-loop spectrum with the unstable part mirrored."""
    k = A_block.shape[0]
    if generic:
        return np.linspace(0.1, 0.6, k) if pl.discrete else -np.linspace(1.0, 3.0, k)
    ev = np.linalg.eigvals(A_block)
    if pl.discrete:
        return np.where(np.abs(ev) >= 0.95, 0.9 * ev / np.maximum(np.abs(ev), 1e-300), ev)
    out = -np.abs(ev.real) - 0.2 + 1j * ev.imag
    real = np.abs(ev.imag) == 0
    out[real] -= 0.01 * np.arange(int(real.sum()))  # mirrored real poles must stay distinct
    return out


@pytest.mark.parametrize("big", [False, True])
def test_geometric_random_plants(big):  # noqa: C901
    rng = np.random.default_rng(640 + big)
    for i in range(25 if big else 50):
        pl = _random_case(rng, big)
        form = "reduced" if i % 2 else "full"
        base = design("uifdf-geometric", pl, form=form)
        check_decoupled(pl, base.generator.system, rng)  # Riccati gains
        blk = base.generator.matrices["A221"]
        # requested poles only where placement is well conditioned (blocks of order <= 8); the large
        # blocks with 1-2 d-free outputs keep the Riccati gain checked above
        want = _requested(pl, blk, generic=True) if blk.shape[0] <= 8 else np.zeros(0)
        opts = {"form": form}
        if want.size:
            opts["poles"] = _poles_arg(want)
        res = design("uifdf-geometric", pl, **opts)
        if want.size:  # large single/double-output blocks: eigenvalue conditioning limits the accuracy
            tol = 1e-6 if blk.shape[0] <= 8 else 0.1
            assert res.checks["pole_relative_error_residual_block"] < tol
        assert res.checks["invariance_residual"] < 1e-12 and res.checks["output_residual"] < 1e-12
        check_decoupled(pl, res.generator.system, rng)


def test_gefang_random_plants():
    """The joint solve on general random plants (F_d, D ≠ 0 in some, any E_d): at least 12 of the 15 are
    designed, with the exact Jordan block G = qI + N, and decouple d exactly (checks of
    test_design_uio). The rest may refuse (exit 3 naming the rejected orders) — never a wrong observer."""
    from fdi_cli.errors import MethodNotApplicable

    rng = np.random.default_rng(650)
    outcomes = []
    for _ in range(50):
        pl = _random_case(rng, False)
        q = 0.3 if pl.discrete else -1.5
        try:
            res = design("uido-gefang", pl, pole=q)
        except MethodNotApplicable as exc:
            assert "orders tried" in str(exc)
            outcomes.append("refused")
            continue
        G = res.generator.system.A
        s = G.shape[0]
        assert np.allclose(G, q * np.eye(s) + np.diag(np.ones(s - 1), -1))  # exact Jordan block
        check_decoupled(pl, res.generator.system, rng)
        outcomes.append("designed")
    assert len(outcomes) == 50 and outcomes.count("designed") >= 40, outcomes
