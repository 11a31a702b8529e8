"""simulate.uncertain.simulate_systems: several discrete systems (one per sampled plant, state orders may differ)
driven by one input in one batched recursion give, system by system, what simulate.lti.simulate gives alone, and
what the state-space recursion x⁺ = A x + B u, y = C x + D u gives written out by hand."""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.statespace import SS
from fdi_cli.simulate.lti import simulate
from fdi_cli.simulate.uncertain import simulate_systems


def _random_system(rng, n: int, nu: int = 2, ny: int = 3) -> SS:
    A = rng.standard_normal((n, n))
    A *= 0.9 / max(np.max(np.abs(np.linalg.eigvals(A))), 1e-12)  # spectral radius 0.9: bounded outputs
    return SS(A, rng.standard_normal((n, nu)), rng.standard_normal((ny, n)), rng.standard_normal((ny, nu)), 0.1)


def _by_hand(s: SS, U: np.ndarray) -> np.ndarray:
    x, Y = np.zeros(s.n), np.empty((U.shape[0], s.C.shape[0]))
    for k, u in enumerate(U):
        Y[k] = s.C @ x + s.D @ u
        x = s.A @ x + s.B @ u
    return Y


def test_each_system_as_alone_and_as_by_hand():
    rng = np.random.default_rng(3)
    systems = [_random_system(rng, n) for n in (3, 5, 1, 5)]  # different orders: padded to one
    U = rng.standard_normal((150, 2))
    Y = simulate_systems(systems, U)
    assert Y.shape == (4, 150, 3)
    for s, y in zip(systems, Y):
        ref = _by_hand(s, U)
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(y - simulate(s, U)[0])) <= 1e-12 * scale
        assert np.max(np.abs(y - ref)) <= 1e-12 * scale
