"""``uifdf-eigen`` (Ding 2008, Sec. 6.4.1, Alg. 6.5) and ``ui-freq`` (Ding 2008, Sec. 6.3, Alg. 6.3).

The digest (Ch. 5-6, §2) prints no numbers for Alg. 6.3 or Alg. 6.5; the LIP100 case of Ex 6.4
(E_d = B, d = friction) is used as the reference plant: dim S* = 3, the actuator fault f_A (the d
direction) invisible, the sensor faults seen, requested poles assigned.
Seeded random plants where Thm 6.2 holds (n = 2..10): the checks of test_design_uio.check_decoupled
(‖R_d‖∞ ≤ 1e-8‖R_f‖∞ on a grid, R_u ≤ 1e-9, stable, every Thm-6.2-decouplable fault seen).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant
from observer_plants import design, lip100
from test_design_uio import check_decoupled

from fdi_cli.analysis.decoupling import puidp
from fdi_cli.errors import MethodNotApplicable, SpecError


def _case(rng):
    while True:
        m = int(rng.integers(2, 6))
        kd = int(rng.integers(1, m))
        n = int(rng.integers(2, 11))
        dom = "discrete" if rng.random() < 0.4 else "continuous"
        pl = random_plant(rng, n=n, m=m, ku=int(rng.integers(1, 3)), kd=kd, kf=3, domain=dom,
                          feedthrough=bool(rng.random() < 0.4))
        if puidp(pl)["solvable"]:
            return pl


def _fmt(p):
    return [str(complex(z)) if abs(complex(z).imag) > 0 else float(np.real(z)) for z in p]


def test_lip100_eigen_requested_poles():
    pl = lip100()
    res = design("uifdf-eigen", pl, poles=["-5+1j", "-5-1j", -6], poles_complement=[-8])
    c = res.checks
    assert c["dim_S"] == 3 and c["residual_order"] == 3 and c["decoupled_rows"] == 3
    ev = np.sort_complex(res.generator.system.poles())
    assert np.allclose(ev, np.sort_complex(np.array([-8, -6, -5 - 1j, -5 + 1j])), atol=1e-8)
    assert c["invariance_residual"] < 1e-12 and c["TEd_LFd_relative"] < 1e-12
    fr = c["fault_relative_transfer"]
    assert fr["f_A"] < 1e-12 and min(fr["f_S1"], fr["f_S2"], fr["f_S3"]) > 0.1
    check_decoupled(pl, res.generator.system, np.random.default_rng(1))


@pytest.mark.parametrize("pf", ["annihilator", "elimination"])
def test_lip100_ui_freq(pf):
    pl = lip100()
    res = design("ui-freq", pl, post_filter=pf, poles=[-4, -5, -6, -7])
    c = res.checks
    assert c["residuals"] == 2 and c["R_Gd_relative"] < 1e-12 and c["pole_relative_error"] < 1e-8
    assert c["filter_order"] == (3 if pf == "annihilator" else 12)
    fr = c["fault_relative_transfer"]
    assert fr["f_A"] < 1e-12 and min(fr["f_S1"], fr["f_S2"], fr["f_S3"]) > 0.1
    check_decoupled(pl, res.generator.system, np.random.default_rng(2))


def test_ui_freq_filter_poles():
    res = design("ui-freq", lip100(), poles_filter=[-1, -2, -3])
    R = res.generator.matrices
    assert np.allclose(np.sort(np.linalg.eigvals(R["R_A"]).real), [-3, -2, -1], atol=1e-8)


def test_eigen_random_plants():
    """50 random plants; a design whose own verification fails must refuse (exit 3), never leak d —
    allowed for at most 2 plants (eigenvector conditioning of A − LC, seen once: R_d 6e-7 > 1e-7)."""
    from fdi_cli.errors import NumericsError

    rng = np.random.default_rng(650)
    refused = 0
    for i in range(50):
        pl = _case(rng)
        try:
            base = design("uifdf-eigen", pl).checks
        except NumericsError as exc:
            assert "does not verify" in str(exc)
            refused += 1
            continue
        if i % 2:
            res = design("uifdf-eigen", pl)
        else:
            k, kc = base["residual_order"], pl.n - base["dim_S"]
            grid = np.linspace(0.1, 0.6, k + kc) if pl.discrete else -np.linspace(1.0, 3.0, k + kc) - 0.013
            opts = {"poles": _fmt(grid[:k])} if k else {}
            if kc:
                opts["poles_complement"] = _fmt(grid[k:])
            res = design("uifdf-eigen", pl, **opts)
            assert res.checks["pole_relative_error"] < 1e-5  # eigenvalue sensitivity of A - LC
        check_decoupled(pl, res.generator.system, rng)
    assert refused <= 2, refused


def test_ui_freq_random_plants():
    rng = np.random.default_rng(651)
    done = 0
    for _ in range(50):
        pl = _case(rng)
        res = design("ui-freq", pl)
        check_decoupled(pl, res.generator.system, rng)
        if pl.kd == 1:
            res = design("ui-freq", pl, post_filter="elimination")
            check_decoupled(pl, res.generator.system, rng)
            done += 1
    assert done >= 5


def test_not_applicable():
    rng = np.random.default_rng(5)
    pl = random_plant(rng, n=3, m=2, kd=2, kf=2)  # k_d = m: no decoupling (Thm 6.2)
    for name in ("uifdf-eigen", "ui-freq"):
        with pytest.raises(MethodNotApplicable, match="Thm 6.2"):
            design(name, pl)
    rng = np.random.default_rng(6)
    pl = random_plant(rng, n=3, m=3, kd=2, kf=2)
    with pytest.raises(MethodNotApplicable, match="k_d = 1"):
        design("ui-freq", pl, post_filter="elimination")
    with pytest.raises(SpecError, match=r"options\.poles_complement: expected n - dim S\* = \d+ values") as exc:
        design("uifdf-eigen", lip100(), poles_complement=[-1, -2])  # a wrong option shape is bad input: exit 2
    assert exc.value.exit_code == 2
