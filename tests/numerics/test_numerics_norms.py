"""System norms against closed-form values (fdi_cli.numerics.norms)."""
import math

import numpy as np
import pytest

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.norms import (
    frequency_grid,
    generalised_h2_norm,
    h2_norm,
    hinf_norm,
    hminus_details,
    hminus_index,
    peak_to_peak_bound,
    sigma_over_frequency,
)
from fdi_cli.numerics.statespace import SS

first = SS([[-2.0]], [[1.0]], [[3.0]], [[0.0]])  # 3/(s+2)


def test_first_order_continuous():
    assert hinf_norm(first) == pytest.approx(1.5, rel=1e-8)
    assert h2_norm(first) == pytest.approx(3 / math.sqrt(4), rel=1e-10)  # 9/(2·2) = ‖·‖²
    assert generalised_h2_norm(first) == pytest.approx(1.5, rel=1e-10)
    assert peak_to_peak_bound(first) == pytest.approx(1.5, rel=1e-5)  # ∫ 3 e^{-2t} = 1.5


def test_feedthrough_and_zero_system():
    s = SS([[-1.0]], [[1.0]], [[1.0]], [[0.5]])
    assert h2_norm(s) == math.inf and generalised_h2_norm(s) == math.inf
    assert hinf_norm(s) == pytest.approx(1.5, rel=1e-8)
    assert peak_to_peak_bound(s) == pytest.approx(1.5, rel=1e-5)
    assert hminus_index(s) == pytest.approx(0.5, rel=1e-6)  # at ω → ∞
    z = SS(np.diag([-1.0, 2.0]), np.zeros((2, 1)), [[1.0, 1.0]], [[0.0]])
    assert hinf_norm(z) == 0.0 and h2_norm(z) == 0.0


def test_discrete_first_order():
    s = SS([[0.5]], [[1.0]], [[1.0]], [[0.0]], ts=0.1)  # 1/(z-0.5)
    assert hinf_norm(s) == pytest.approx(2.0, rel=1e-8)
    assert h2_norm(s) == pytest.approx(math.sqrt(1 / (1 - 0.25)), rel=1e-10)
    assert generalised_h2_norm(s) == pytest.approx(math.sqrt(4 / 3), rel=1e-10)
    assert peak_to_peak_bound(s) == pytest.approx(2.0, rel=1e-5)
    assert hminus_index(s) == pytest.approx(2 / 3, rel=1e-6)  # at z = -1
    assert frequency_grid(s)[-1] == pytest.approx(math.pi / 0.1)


def test_resonant_second_order():
    zeta, wn = 0.1, 1.0
    s = SS([[0, 1], [-wn ** 2, -2 * zeta * wn]], [[0], [1.0]], [[1.0, 0]], [[0.0]])
    peak = 1 / (2 * zeta * math.sqrt(1 - zeta ** 2))
    assert hinf_norm(s) == pytest.approx(peak, rel=1e-7)
    assert h2_norm(s) == pytest.approx(math.sqrt(1 / (4 * zeta)), rel=1e-9)
    p2p = peak_to_peak_bound(s)
    assert p2p > hinf_norm(s) * 0.99 and p2p == pytest.approx(6.3869, rel=1e-3)


def test_unstable_raises_but_hidden_unstable_mode_does_not():
    with pytest.raises(NumericsError, match="unstable"):
        hinf_norm(SS(np.diag([-1.0, 2.0]), [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]]))
    with pytest.raises(NumericsError, match="unstable"):
        h2_norm(SS([[0.0]], [[1.0]], [[1.0]], [[0.0]]))
    hidden = SS(np.diag([-1.0, 2.0]), [[1.0], [0.0]], [[1.0, 1.0]], [[0.0]])  # 2 uncontrollable
    assert hinf_norm(hidden) == pytest.approx(1.0, rel=1e-8)
    assert h2_norm(hidden) == pytest.approx(math.sqrt(0.5), rel=1e-9)


def test_sigma_and_hminus_mimo():
    s = SS(-np.eye(2), np.eye(2), np.diag([1.0, 0.2]), np.zeros((2, 2)))
    w = np.array([0.0, 1.0])
    sv = sigma_over_frequency(s, w)
    assert sv.shape == (2, 2)
    np.testing.assert_allclose(sv[0], [1.0, 0.2])
    d = hminus_details(s, omega=np.array([0.0, 1.0, 10.0]))
    assert d["band"] == "given" and d["value"] == pytest.approx(0.2 / math.sqrt(101))
    assert d["method"] == "frequency sweep"
    assert hminus_index(s) == pytest.approx(0.0, abs=1e-12)  # strictly proper: inf at ω → ∞


@pytest.mark.parametrize("seed", range(8))
def test_random_stable_norm_consistency(seed):
    rng = np.random.default_rng(seed)
    n, p, q = 4, 2, 2
    A = rng.standard_normal((n, n))
    A = A - (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    s = SS(A, rng.standard_normal((n, q)), rng.standard_normal((p, n)), np.zeros((p, q)))
    hinf = hinf_norm(s)
    sweep = sigma_over_frequency(s, frequency_grid(s, 2000))[:, 0].max()
    assert hinf >= sweep * (1 - 1e-9) and hinf <= sweep * 1.05
    assert generalised_h2_norm(s) <= h2_norm(s) * (1 + 1e-12)
    assert peak_to_peak_bound(s) >= hinf / np.sqrt(p) * (1 - 1e-4)  # ‖M‖₂ ≤ √p ‖M‖∞, |G_ij| ≤ ‖h_ij‖₁
