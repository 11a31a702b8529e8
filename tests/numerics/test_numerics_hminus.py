"""H− index / H∞ norm by LMI (Ding 2008, Thm 7.13, Cor. 7.6, Lemmas 7.8–7.9), the filter Riccati
equation / CIOF (Lemmas 7.4–7.5) and the finite-band H− index; reference values recomputed from the book's
Ch. 7 examples with the corrections stated at each test.

The LMI values are compared with the independent frequency sweep (fdi_cli.numerics.norms) and with
slycot (hinf_norm). 25 random systems per case by default; 75 more per case (100 in all) under
``@pytest.mark.slow`` (scaled by FDI_SLOW_BUDGET).
"""

from __future__ import annotations

import numpy as np
import pytest
from budget import scaled

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.factorization import ciof, coinner_error, filter_riccati
from fdi_cli.numerics.hminus import hinf_lmi, hminus_band, hminus_lmi
from fdi_cli.numerics.norms import hinf_norm, hminus_index
from fdi_cli.numerics.statespace import SS

CASES = [(False, "injective"), (False, "surjective"), (True, "injective"), (True, "surjective")]


def random_system(rng, discrete: bool, case: str, nmax: int = 6) -> SS:
    from scipy.linalg import expm

    n = int(rng.integers(1, nmax + 1))
    if case == "injective":
        k = int(rng.integers(1, 4))
        m = k + int(rng.integers(0, 3))
    else:
        m = int(rng.integers(1, 4))
        k = m + int(rng.integers(0, 3))
    A = rng.standard_normal((n, n))
    A = A - (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.1, 1.0)) * np.eye(n)
    ts = None
    if discrete:
        ts = 0.3
        A = expm(ts * A)
    return SS(A, rng.standard_normal((n, k)), rng.standard_normal((m, n)), rng.standard_normal((m, k)), ts)


def _run_cases(count: int, seed: int, with_hinf: int):
    worst = {}
    for discrete, case in CASES:
        rng = np.random.default_rng(seed + 7 * discrete + (case == "surjective"))
        w_hm, w_hi = 0.0, 0.0
        for i in range(count):
            sys = random_system(rng, discrete, case)
            r = hminus_lmi(sys, case)
            sw = hminus_index(sys)
            assert r["status"] in ("optimal", "optimal_inaccurate")
            assert r["verification"] >= -1e-7
            rel = abs(r["value"] - sw) / sw
            assert rel < 1e-3, (discrete, case, i, r["value"], sw)
            w_hm = max(w_hm, rel)
            if i < with_hinf:
                h = hinf_lmi(sys)
                ref = hinf_norm(sys)
                rel_h = abs(h["value"] - ref) / ref
                assert rel_h < 1e-4, (discrete, case, i, h["value"], ref)
                w_hi = max(w_hi, rel_h)
        worst[(discrete, case)] = (w_hm, w_hi)
    return worst


def test_hminus_lmi_vs_sweep_and_brl_vs_slycot_25_per_case():
    worst = _run_cases(25, 100, 25)
    for key, (a, b) in worst.items():
        assert a < 1e-3 and b < 1e-4, key


@pytest.mark.slow
def test_hminus_lmi_vs_sweep_100_per_case():
    # 75 more systems per case (other seeds) at the full budget: with the 25 above, 100 per case
    count = scaled(75)
    _run_cases(count, 5000, count)


def test_reference_cases_surjective_dual_consistency():
    """G surjective and Gᵀ injective have the same index (the case II LMI is the dual of case I)."""
    rng = np.random.default_rng(3)
    for discrete in (False, True):
        sys = random_system(rng, discrete, "surjective")
        dual = SS(sys.A.T, sys.C.T, sys.B.T, sys.D.T, sys.ts)
        a = hminus_lmi(sys, "surjective")["value"]
        b = hminus_lmi(dual, "injective")["value"]
        assert abs(a - b) / b < 1e-5


def test_hminus_lmi_rank_condition_failure_is_named():
    sys = SS(-np.eye(2), np.ones((2, 2)), np.eye(2), np.array([[1.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(NumericsError, match="lacks full column rank"):
        hminus_lmi(sys, "injective")
    wide = SS(-np.eye(2), np.ones((2, 3)), np.eye(2), np.zeros((2, 3)))
    with pytest.raises(NumericsError, match="full row rank"):
        hminus_lmi(wide, "surjective")


def test_hinf_lmi_unstable_is_an_error():
    with pytest.raises(NumericsError, match="not stable"):
        hinf_lmi(SS(np.array([[0.5]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))))


def test_finite_band_hminus_is_labelled_and_positive_for_strictly_proper():
    sys = SS(np.array([[-1.0]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)))
    assert hminus_index(sys) < 1e-6  # whole axis incl. ∞: 0
    r = hminus_band(sys, (0.0, 1.0))
    assert "finite-band" in r["label"] and r["band"] == [0.0, 1.0]
    assert abs(r["value"] - 1 / np.sqrt(2)) < 1e-6  # |1/(1+jω)| at ω = 1


def test_ciof_coinner_ct_and_dt():
    rng = np.random.default_rng(11)
    for discrete in (False, True):
        sys = random_system(rng, discrete, "surjective")
        Mh, Nh, ric = ciof(sys)
        assert coinner_error(Nh) < 1e-9
        assert ric.residual < 1e-10 and ric.stability_margin > 0
        # G = M̂⁻¹ N̂  ⇔  M̂ G = N̂ at test points
        z = np.array([0.3 + 0.7j, 1.5j]) if not discrete else np.exp(1j * np.array([0.4, 2.0]))
        G, M, N = sys.freqresp(z), Mh.freqresp(z), Nh.freqresp(z)
        assert np.allclose(M @ G, N, atol=1e-10)


def test_example_7_1_kalman_filter_gain_and_fdf_predictor_gain():
    """Ding 2008 Ex. 7.1 with the corrected B_d = [−0.0653; 3.4462] (the printed B_d does not reproduce Ex. 7.1's numbers)."""
    from fdi_cli.design.observer_parity.fdf import riccati_gain

    A = np.array([[0.6333, -0.0672], [2.0570, 0.6082]])
    C = np.array([[-152.7568, 1.2493], [0, 1.0000]])
    Eeta = np.array([[-0.0653], [3.4462]])
    Snu = np.diag([0.0025, 1.2172e-5])
    E = np.hstack([Eeta * np.sqrt(0.0012), np.zeros((2, 2))])
    Fm = np.hstack([np.zeros((2, 1)), np.sqrt(Snu)])
    ric = filter_riccati(A, C, E, Fm, True)
    X = ric.P
    Lf = X @ C.T @ np.linalg.inv(C @ X @ C.T + Snu)  # filter gain printed by the book
    assert np.max(np.abs(Lf - np.array([[-0.0025, -0.0086], [0.0122, 0.9487]]))) <= 2e-4
    assert np.allclose(ric.L, A @ Lf, atol=1e-10)  # the FDF/predictor gain is A·L
    Lp = riccati_gain(A, C, Eeta @ (0.0012 * Eeta.T), Snu, True)
    assert np.allclose(Lp, A @ Lf, rtol=1e-6, atol=1e-10)


EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
EHSA_Ed = np.array([[0], [-1 / 7], [0], [0], [0]])


def test_example_7_4_h2_gain_and_failed_stabilising_condition():
    """Ding 2008 Ex. 7.4 (EHSA, extended E_d = [E_d, 0], F_d = [0, I₂], as the example's numbers require): L₂ and tr(CXCᵀ);
    A3 of Thm 7.9 fails at ω = 0, so the strict routine must refuse the non-stabilising solution."""
    Ed = np.hstack([EHSA_Ed, np.zeros((5, 2))])
    Fd = np.hstack([np.zeros((2, 1)), np.eye(2)])
    # scipy ≥ 1.15 refuses in its own solver ("no stabilising solution"), older ones return the
    # solution and fdi's own check refuses it ("not stabilising"): either way it is refused
    with pytest.raises(NumericsError, match="no stabilising solution|not stabilising"):
        filter_riccati(EHSA_A, EHSA_C, Ed, Fd, False)
    r = filter_riccati(EHSA_A, EHSA_C, Ed, Fd, False, require_stabilising=False)
    assert abs(r.L[1, 0] / -0.067998 - 1) < 1e-3
    assert abs(r.L[3, 0] / 6.68898e4 - 1) < 1e-3
    assert abs(np.trace(EHSA_C @ r.P @ EHSA_C.T) / 66889.79 - 1) < 1e-3
    assert r.residual < 1e-8
