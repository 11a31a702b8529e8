"""TimeDomain: every per-domain decision checked in both domains against scipy or an independent formula."""

import math

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm

from fdi_cli.numerics import stability
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain

CT, DT = TimeDomain(None), TimeDomain(0.1)
RNG = np.random.default_rng(7)


def _stable(n: int, discrete: bool) -> np.ndarray:
    A = RNG.standard_normal((n, n))
    if discrete:
        return 0.9 * A / max(np.abs(np.linalg.eigvals(A)))
    return A - (max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)


def test_of_and_names():
    assert TimeDomain.of(False, 0.2) == CT and TimeDomain.of(True, 0.1) == DT
    assert TimeDomain.of(True).ts == 1.0  # one sample as the time unit
    assert (CT.name, DT.name) == ("continuous", "discrete")
    assert (CT.boundary_name, DT.boundary_name) == ("the jω axis", "the unit circle")
    assert CT.unstable_region == "with Re >= 0" and "unit circle" in DT.unstable_region
    assert CT.nyquist == math.inf and DT.nyquist == pytest.approx(math.pi / 0.1, rel=1e-15)


@pytest.mark.parametrize("domain", [CT, DT], ids=["ct", "dt"])
def test_stability_delegates_to_the_one_predicate(domain):
    pts = np.array([-1.0, -1e-3, 0.0, 0.5, 0.999, 1.0, 1.5, 0.3 + 0.99j, -0.2 + 5j])
    for p in pts:
        assert domain.is_stable([p]) == stability.is_stable([p], domain.discrete)
    assert np.array_equal(domain.on_boundary(pts), stability.on_boundary(pts, domain.discrete))
    # the definitions themselves: Re < 0 (CT), |z| < 1 (DT), with margins far from these points
    assert CT.is_stable([-1.0, -0.2 + 5j]) and not CT.is_stable([0.5])
    assert DT.is_stable([0.5, 0.3 + 0.9j]) and not DT.is_stable([1.5])
    assert CT.on_boundary([5j]).all() and DT.on_boundary([np.exp(0.7j)]).all()
    assert not CT.on_boundary([-1.0]).any() and not DT.on_boundary([0.5]).any()


@pytest.mark.parametrize("discrete", [False, True], ids=["ct", "dt"])
def test_boundary_points_give_scipys_frequency_response(discrete):
    ts = 0.1 if discrete else None
    A = _stable(3, discrete)
    B, C, D = RNG.standard_normal((3, 1)), RNG.standard_normal((1, 3)), np.array([[0.3]])
    w = np.array([0.0, 0.5, 3.0, 20.0, 31.0])
    G = SS(A, B, C, D, ts).at_frequencies(w)[:, 0, 0]
    if discrete:
        _, ref = signal.dfreqresp(signal.StateSpace(A, B, C, D, dt=ts), w * ts)  # w in rad/sample
    else:
        _, ref = signal.freqresp(signal.StateSpace(A, B, C, D), w)
    np.testing.assert_allclose(G, ref, rtol=1e-10)
    assert complex(TimeDomain.of(discrete, ts).boundary_points(0.0)) == (1.0 if discrete else 0.0)


def test_boundary_end_points():
    """The unit circle closes at ω = π/ts (z = −1); the jω axis runs to s = ∞, where G(∞) = D."""
    assert DT.boundary_points(DT.nyquist) == pytest.approx(-1.0, abs=1e-15)
    assert CT.boundary_at_infinity and not DT.boundary_at_infinity
    A, B, C, D = _stable(2, False), np.ones((2, 1)), np.ones((1, 2)), np.array([[0.7]])
    g = SS(A, B, C, D).at_frequencies(np.array([1e9]))[0, 0, 0]
    assert abs(g - 0.7) < 1e-7


@pytest.mark.parametrize("discrete", [False, True], ids=["ct", "dt"])
def test_lyapunov_against_an_independent_kronecker_solve(discrete):
    domain = TimeDomain.of(discrete, 0.1)
    n = 4
    A = _stable(n, discrete)
    Bq = RNG.standard_normal((n, 2))
    Q = Bq @ Bq.T
    P, res, scale = domain.lyapunov(A, Q)
    eye = np.eye(n)
    # vec(A P Aᵀ) = (A ⊗ A) vec P, vec(A P + P Aᵀ) = (I ⊗ A + A ⊗ I) vec P (column-major vec)
    K = np.kron(A, A) - np.eye(n * n) if discrete else np.kron(eye, A) + np.kron(A, eye)
    P_ref = np.linalg.solve(K, -Q.reshape(-1, order="F")).reshape(n, n, order="F")
    np.testing.assert_allclose(P, P_ref, rtol=1e-9, atol=1e-12 * np.abs(P_ref).max())
    assert res <= 1e-12 * scale
    # the returned residual is the residual of the stated equation
    R = A @ P @ A.T - P + Q if discrete else A @ P + P @ A.T + Q
    assert res == pytest.approx(np.linalg.norm(R, 2), rel=1e-6, abs=1e-15)


def test_c2d_against_scipy_zoh():
    A, B = _stable(3, False), RNG.standard_normal((3, 2))
    Ad, Bd = CT.c2d(A, B, 0.05)
    Ar, Br, *_ = signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 2))), 0.05, method="zoh")
    np.testing.assert_allclose(Ad, Ar, rtol=1e-12)
    np.testing.assert_allclose(Bd, Br, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Ad, expm(A * 0.05), rtol=1e-12)
    Ad2, Bd2 = DT.c2d(Ad, Bd, 0.05)  # a discrete system stays as it is
    assert Ad2 is Ad and Bd2 is Bd


def test_ss_c2d_and_in_domain():
    sys = SS(_stable(2, False), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)))
    d = sys.c2d(0.2)
    assert d.ts == 0.2
    np.testing.assert_allclose(d.A, expm(sys.A * 0.2), rtol=1e-12)
    assert d.c2d(0.5) is d
    empty = SS(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2))).c2d(0.1)
    assert empty.ts == 0.1 and empty.n == 0 and np.array_equal(empty.D, np.ones((1, 2)))
    assert sys.in_domain(TimeDomain(0.2)).ts == 0.2 and sys.in_domain(CT) is sys and d.in_domain(DT) is d
    with pytest.raises(ValueError, match="continuous-time generator"):
        d.in_domain(CT)
    assert CT.sampling_to(DT) == 0.1 and CT.sampling_to(CT) is None and DT.sampling_to(TimeDomain(0.3)) is None


def test_time_axis():
    """Windows and signal norms: samples in discrete time, seconds in continuous time."""
    assert DT.sample_duration(0.1) == 1 and isinstance(DT.sample_duration(0.1), int)
    assert CT.sample_duration(0.05) == 0.05
    assert DT.time_unit == 0.1 and CT.time_unit == 1.0
    # the ℓ2 norm of a sampled sine over whole periods: Σ y_k² dt ≈ ∫ y² dt = T/2 (CT) and Σ y_k² = N/2 (DT)
    ts, N = 0.01, 1000
    y = np.sin(2 * np.pi * np.arange(N) * ts)
    assert float((y ** 2).sum()) * CT.sample_duration(ts) == pytest.approx(N * ts / 2, rel=1e-9)
    assert float((y ** 2).sum()) * DT.sample_duration(ts) == pytest.approx(N / 2, rel=1e-9)


def test_continuous_poles_invert_sampling():
    s = np.array([-1.0, -0.5 + 2j, -0.5 - 2j])
    z = np.exp(s * 0.1)
    np.testing.assert_allclose(DT.continuous_poles(z), s, rtol=1e-12)
    np.testing.assert_array_equal(CT.continuous_poles(s), s)
    assert DT.continuous_poles(np.array([0.0, 0.5])).size == 1  # deadbeat poles dropped


@pytest.mark.parametrize("discrete", [False, True], ids=["ct", "dt"])
def test_h2_output_gramian_is_the_impulse_response_energy(discrete):
    from scipy.integrate import quad

    domain = TimeDomain.of(discrete, 0.1)
    A = _stable(3, discrete)
    B, C = RNG.standard_normal((3, 2)), RNG.standard_normal((2, 3))
    D = RNG.standard_normal((2, 2)) if discrete else np.zeros((2, 2))
    M = domain.h2_output_gramian(C, domain.lyapunov(A, B @ B.T)[0], D)
    if discrete:  # Σ_k h(k) h(k)ᵀ, h(0) = D, h(k) = C A^{k−1} B
        ref, X = D @ D.T, B.copy()
        for _ in range(2000):
            ref, X = ref + (C @ X) @ (C @ X).T, A @ X
    else:  # ∫₀^∞ C e^{At} B Bᵀ e^{Aᵀt} Cᵀ dt, entry by entry
        def h(t):
            return C @ expm(A * t) @ B

        ref = np.array([[quad(lambda t, i=i, j=j: (h(t) @ h(t).T)[i, j], 0, np.inf, epsabs=1e-13)[0]
                         for j in range(2)] for i in range(2)])
    np.testing.assert_allclose(M, ref, rtol=1e-7, atol=1e-10 * np.abs(ref).max())


def test_examples_run():
    import doctest

    import fdi_cli.numerics.timedomain as mod

    result = doctest.testmod(mod)
    assert result.attempted >= 1 and result.failed == 0
