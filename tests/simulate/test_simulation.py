"""Simulation kernels: vectorised LTI simulation against python-control, switched segments,
evaluation functions (Ding 2008, Sec. 9.3) against naive loops, signal generators, disturbance
bounds (met with equality), Gaussian noise statistics and the closed loop of Sec. 3.6."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.model.plant import DisturbanceGroup
from fdi_cli.numerics.statespace import SS
from fdi_cli.simulate.lti import simulate, simulate_segments


def random_discrete(rng, n, nu, ny):
    A = rng.standard_normal((n, n))
    A *= 0.95 / max(np.abs(np.linalg.eigvals(A)).max(), 1e-9)
    return SS(A, rng.standard_normal((n, nu)), rng.standard_normal((ny, n)), rng.standard_normal((ny, nu)), 0.1)


def naive_sim(sys, U, x0=None):
    x = np.zeros(sys.n) if x0 is None else np.array(x0, float)
    Y = np.zeros((U.shape[0], sys.n_outputs))
    for k in range(U.shape[0]):
        Y[k] = sys.C @ x + sys.D @ U[k]
        x = sys.A @ x + sys.B @ U[k]
    return Y, x


@pytest.mark.parametrize("seed", range(5))
def test_simulate_matches_control_forced_response(seed):
    import control

    rng = np.random.default_rng(seed)
    n, nu, ny = 1 + seed, 1 + seed % 3, 1 + (seed + 1) % 3
    sys = random_discrete(rng, n, nu, ny)
    runs, N = 4, 200
    U = rng.standard_normal((runs, N, nu))
    x0 = rng.standard_normal((runs, n))
    Y = simulate(sys, U, x0, chunk=3)  # chunk < runs exercises the chunking
    csys = control.ss(sys.A, sys.B, sys.C, sys.D, sys.ts)
    T = np.arange(N) * sys.ts
    for i in range(runs):
        ref = control.forced_response(csys, T, U[i].T, X0=x0[i]).outputs
        ref = np.atleast_2d(ref).T if ny == 1 else ref.T
        scale = np.abs(ref).max()
        assert np.abs(Y[i] - ref.reshape(N, ny)).max() <= 1e-9 * scale


def test_simulate_segments_one_segment_and_switch():
    rng = np.random.default_rng(11)
    s1 = random_discrete(rng, 3, 2, 2)
    s2 = random_discrete(rng, 3, 2, 2)
    U = rng.standard_normal((3, 60, 2))
    x0 = rng.standard_normal(3)
    np.testing.assert_allclose(simulate_segments([(0, s1)], U, x0), simulate(s1, U, x0), rtol=0, atol=1e-12)
    # switch at k = 25: state carries over
    Y = simulate_segments([(0, s1), (25, s2)], U, x0)
    for i in range(3):
        y1, x = naive_sim(s1, U[i, :25], x0)
        y2, _ = naive_sim(s2, U[i, 25:], x)
        ref = np.vstack([y1, y2])
        np.testing.assert_allclose(Y[i], ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


def naive_eval(r, function, nw):
    runs, N, _ = r.shape
    J = np.zeros((runs, N))
    for i in range(runs):
        for k in range(N):
            win = r[i, max(0, k - nw + 1):k + 1]  # samples before the start count as zero
            if function == "peak":
                J[i, k] = np.linalg.norm(r[i, k])
            elif function == "rms":
                J[i, k] = np.sqrt((win ** 2).sum() / nw)
            else:
                J[i, k] = np.linalg.norm(win.sum(axis=0)) / nw
    return J


@pytest.mark.parametrize("function", ["rms", "peak", "average"])
@pytest.mark.parametrize("nw", [1, 7, 500])
def test_evaluate_against_naive_loop(function, nw):
    from fdi_cli.evaluation.functions import evaluate

    r = np.random.default_rng(4).standard_normal((3, 80, 2)) + 0.3
    np.testing.assert_allclose(evaluate(r, function, nw), naive_eval(r, function, nw), rtol=1e-10, atol=1e-12)


# ---- signals -------------------------------------------------------------------------------------

def test_known_inputs():
    from fdi_cli.simulate.signals import known_input, time_grid

    rng = np.random.default_rng(0)
    t = time_grid(10.0, 0.1)
    assert t.size == 101 and t[-1] == pytest.approx(10.0)
    u = known_input({"kind": "step", "value": np.array([1.0, 2.0]), "start": 2.0}, t, 2, rng)
    np.testing.assert_array_equal(u[t < 2.0 - 1e-9], 0.0)
    np.testing.assert_array_equal(u[t >= 2.0 + 1e-9], np.tile([1.0, 2.0], ((t >= 2.0 + 1e-9).sum(), 1)))
    u = known_input({"kind": "sine", "amplitude": np.array([2.0]), "frequency": 0.5,
                     "offset": np.array([1.0])}, t, 2, rng)
    np.testing.assert_allclose(u[:, 1], 1.0 + 2.0 * np.sin(2 * np.pi * 0.5 * t))
    u = known_input({"kind": "prbs", "amplitude": np.array([3.0]), "period": 0.5}, t, 1, rng)
    assert set(np.unique(u)) <= {-3.0, 3.0}
    # held for period / ts = 5 samples
    blocks = u[:100, 0].reshape(20, 5)
    assert np.all(blocks == blocks[:, :1])
    u = known_input({"kind": "table", "time": np.array([0.0, 5.0, 10.0]),
                     "values": np.array([[0.0], [10.0], [0.0]])}, t, 1, rng)
    np.testing.assert_allclose(u[:, 0], np.interp(t, [0, 5, 10], [0, 10, 0]))
    assert known_input(None, t, 2, rng).shape == (101, 2)


@pytest.mark.parametrize("sc,expect", [
    ({"shape": "step", "start": 3.0, "magnitude": 2.0}, lambda tau: 2.0 + 0 * tau),
    ({"shape": "ramp", "start": 3.0, "slope": 0.5}, lambda tau: 0.5 * tau),
    ({"shape": "ramp", "start": 3.0, "magnitude": -2.0, "duration": 4.0},
     lambda tau: -0.5 * np.minimum(tau, 4.0)),
    ({"shape": "sine", "start": 3.0, "magnitude": 1.5, "frequency": 0.25},
     lambda tau: 1.5 * np.sin(2 * np.pi * 0.25 * tau)),
    ({"shape": "pulse", "start": 3.0, "magnitude": 4.0, "duration": 1.0}, lambda tau: np.where(tau < 1.0, 4.0, 0.0)),
])
def test_fault_shapes(sc, expect):
    from fdi_cli.simulate.signals import fault_signal, time_grid

    t = time_grid(10.0, 0.1)
    f = fault_signal(sc, t)
    before = t < 3.0 - 1e-9
    np.testing.assert_array_equal(f[before], 0.0)
    tau = t[~before] - 3.0
    np.testing.assert_allclose(f[~before], expect(tau), atol=1e-12)


@pytest.mark.parametrize("signal", ["random", "sine", "constant"])
def test_disturbances_meet_bound_with_equality(signal):
    from fdi_cli.simulate.signals import disturbance_signals, time_grid

    t = time_grid(20.0, 0.05)
    groups = [DisturbanceGroup("a", (0, 1), "l2", 2.5, signal), DisturbanceGroup("b", (2,), "peak", 0.3, signal)]
    d = disturbance_signals(groups, t, 40, np.random.default_rng(2), energy_dt=0.05)
    energy = np.sqrt((d[:, :, :2] ** 2).sum(axis=(1, 2)) * 0.05)  # ∫ ‖d‖² dt for a ZOH signal
    np.testing.assert_allclose(energy, 2.5, rtol=1e-12)
    peak = np.abs(d[:, :, 2]).max(axis=1)
    np.testing.assert_allclose(peak, 0.3, rtol=1e-12)
    # discrete plants: energy is Σ ‖d_k‖² (energy_dt = 1)
    d = disturbance_signals(groups[:1], t, 5, np.random.default_rng(3), energy_dt=1.0)
    np.testing.assert_allclose(np.sqrt((d ** 2).sum(axis=(1, 2))), 2.5, rtol=1e-12)
    # peak bound of a vector group is on the Euclidean norm
    g = [DisturbanceGroup("v", (0, 1), "peak", 0.7, signal)]
    d = disturbance_signals(g, t, 5, np.random.default_rng(4), energy_dt=0.05)
    np.testing.assert_allclose(np.linalg.norm(d, axis=2).max(axis=1), 0.7, rtol=1e-12)
    # distinct runs differ
    assert not np.allclose(d[0], d[1])


def test_signals_written_into_a_given_array_are_the_numbers_drawn_alone():
    """The Monte Carlo blocks pass a slice of one array (simulate.montecarlo._random_inputs): the same numbers as
    a new array; a constant peak-bounded group scaled once per run is the held level scaled at every sample."""
    from fdi_cli.simulate.signals import disturbance_signals, gaussian_noise, time_grid

    t = time_grid(20.0, 0.05)
    groups = [DisturbanceGroup("a", (0, 1), "peak", 0.4, "constant"), DisturbanceGroup("b", (2,), "l2", 1.5, "constant")]
    whole = np.full((7, t.size, 6), np.nan)
    disturbance_signals(groups, t, 7, np.random.default_rng(5), 0.05, whole[:, :, 1:4])
    cov = np.array([[2.0, 0.6], [0.6, 1.0]])
    gaussian_noise(cov, 7, t.size, np.random.default_rng(6), whole[:, :, 4:6])
    alone = disturbance_signals(groups, t, 7, np.random.default_rng(5), 0.05)
    np.testing.assert_array_equal(whole[:, :, 1:4], alone)
    np.testing.assert_array_equal(whole[:, :, 4:6], gaussian_noise(cov, 7, t.size, np.random.default_rng(6)))
    assert np.isnan(whole[:, :, 0]).all()
    rng = np.random.default_rng(5)  # the definition: a level held over the run, scaled to its peak at every sample
    held = np.repeat(rng.standard_normal((7, 1, 2)), t.size, axis=1)
    expect = held * (0.4 / np.sqrt((held ** 2).sum(axis=2)).max(axis=1))[:, None, None]
    np.testing.assert_array_equal(alone[:, :, :2], expect)


def test_gaussian_noise_covariance():
    from fdi_cli.simulate.signals import gaussian_noise

    cov = np.array([[2.0, 0.6, 0.0], [0.6, 1.0, 0.0], [0.0, 0.0, 0.0]])  # PSD, singular
    w = gaussian_noise(cov, 20, 5000, np.random.default_rng(7))
    x = w.reshape(-1, 3)
    S = x.T @ x / x.shape[0]
    # sample covariance of 1e5 samples: standard error of entry (i,j) is sqrt((S_ii S_jj + S_ij^2)/N)
    se = np.sqrt((np.outer(np.diag(cov), np.diag(cov)) + cov ** 2) / x.shape[0])
    assert np.all(np.abs(S - cov) <= 5 * se + 1e-15)
    assert np.abs(x.mean(axis=0)).max() <= 5 * np.sqrt(2.0 / x.shape[0])
    np.testing.assert_array_equal(x[:, 2], 0.0)


# ---- closed loop ---------------------------------------------------------------------------------

def test_loop_system_static_controller_by_hand():
    """Plant x' = A x + B u + Ed d, y = C x + D u + Fd d + v; static positive feedback u = K y + Γ w
    (normalised form of Ding 2008, eq. 3.45). With D = 0.5, K = −2, Γ = 2:
    u = (1 − K D)^-1 (K C x + Γ w + K (Fd d + v)) = (1/2)(−2 C x + 2 w − 2 Fd d − 2 v) = −C x + w − Fd d − v.
    So A_cl = A − B C, and with A = [[0, 1], [−1, −1]], B = [0; 1], C = [1, 0]:
    A_cl = [[0, 1], [−2, −1]], B_cl[w] = [0; 1], y = C x + D u + Fd d + v = 0.5 C x + 0.5 w + 0.5 Fd d + 0.5 v."""
    from fdi_cli.model.plant import Plant
    from fdi_cli.simulate.assembly import loop_system
    from fdi_cli.spec.build import Controller

    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    D = np.array([[0.5]])
    Ed = np.array([[1.0], [0.0]])
    Fd = np.array([[0.2]])
    p = Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=np.zeros((2, 0)), Ff=np.zeros((1, 0)),
              inputs=("u",), outputs=("y",))
    K = Controller(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=np.array([[-2.0]]),
                   Bw=np.zeros((0, 1)), Dw=np.array([[2.0]]), measured=(0,))
    sys, sl = loop_system(p, K)
    assert sys.ts is None
    np.testing.assert_allclose(sys.A, [[0.0, 1.0], [-2.0, -1.0]], atol=1e-14)
    # inputs E = [w, d, (f: none), (w_noise: none), v]
    np.testing.assert_allclose(sys.B[:, sl["ref"]], [[0.0], [1.0]], atol=1e-14)
    np.testing.assert_allclose(sys.B[:, sl["d"]], [[1.0], [-0.2]], atol=1e-14)  # Ed + B(−Fd)
    np.testing.assert_allclose(sys.B[:, sl["v"]], [[0.0], [-1.0]], atol=1e-14)
    # outputs [y; u]
    np.testing.assert_allclose(sys.C, [[0.5, 0.0], [-1.0, 0.0]], atol=1e-14)
    np.testing.assert_allclose(sys.D[:, sl["ref"]], [[0.5], [1.0]], atol=1e-14)
    np.testing.assert_allclose(sys.D[:, sl["d"]], [[0.1], [-0.2]], atol=1e-14)
    np.testing.assert_allclose(sys.D[:, sl["v"]], [[0.5], [-1.0]], atol=1e-14)


def test_loop_system_open_loop_is_plant():
    from conftest import random_plant

    from fdi_cli.simulate.assembly import loop_system

    p = random_plant(np.random.default_rng(1), 3, 2, 2, kd=1, kf=2, feedthrough=True)
    sys, sl = loop_system(p, None)
    np.testing.assert_array_equal(sys.A, p.A)
    np.testing.assert_array_equal(sys.B[:, sl["ref"]], p.B)
    np.testing.assert_array_equal(sys.B[:, sl["f"]], p.Ef)
    np.testing.assert_array_equal(sys.D[:2, sl["ref"]], p.D)
    np.testing.assert_array_equal(sys.D[2:, sl["ref"]], np.eye(2))
