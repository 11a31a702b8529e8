"""Batched H∞ norms (fdi_cli.numerics.hinf_batch) equal the verified scalar norm, also where a
frequency sweep misses the peak (lightly damped modes)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag, expm

from fdi_cli.numerics.hinf_batch import hinf_norms
from fdi_cli.numerics.norms import hinf_norm
from fdi_cli.numerics.statespace import SS


def lightly_damped(rng, n, m, k, discrete, ts=0.05):
    """Random coordinates of n/2 modes with ζ ∈ [0.01, 0.1], ω_n ∈ [0.5, 20] rad/s."""
    blocks = []
    for _ in range(n // 2):
        wn, z = rng.uniform(0.5, 20), rng.uniform(0.01, 0.1)
        re, im = -z * wn, wn * np.sqrt(1 - z * z)
        blocks.append(np.array([[re, im], [-im, re]]))
    T = rng.standard_normal((n, n)) + 2 * np.eye(n)
    A = T @ block_diag(*blocks) @ np.linalg.inv(T)
    if discrete:
        A = expm(A * ts)
    return A, rng.standard_normal((n, k)), rng.standard_normal((m, n)), 0.1 * rng.standard_normal((m, k))


@pytest.mark.parametrize("discrete", [False, True])
@pytest.mark.parametrize("n,m,k", [(2, 1, 1), (4, 2, 3), (6, 3, 2)])
def test_equal_to_the_scalar_norm_on_lightly_damped_systems(discrete, n, m, k):
    rng = np.random.default_rng(100 * n + discrete)
    systems = [lightly_damped(rng, n, m, k, discrete) for _ in range(50)]  # 6 × 50 = 300 samples in all
    A, B, C, D = (np.stack([s[i] for s in systems]) for i in range(4))
    got = hinf_norms(A, B, C, D, discrete=discrete)
    ref = np.array([hinf_norm(SS(*s, 0.05 if discrete else None)) for s in systems])
    assert np.max(np.abs(got - ref) / ref) <= 1e-6


def test_unstable_zero_and_static_systems():
    A = np.stack([np.diag([-1.0, -2.0]), np.diag([0.5, -1.0]), np.diag([-1.0, -3.0])])
    B = np.stack([np.ones((2, 1)), np.ones((2, 1)), np.zeros((2, 1))])
    C = np.ones((1, 2))
    D = np.stack([np.zeros((1, 1)), np.zeros((1, 1)), [[0.3]]])
    got = hinf_norms(A, B, C, D)
    assert got[0] == pytest.approx(1.5, rel=1e-8)  # 1/(s+1) + 1/(s+2) peaks at ω = 0
    assert got[1] == np.inf
    assert got[2] == pytest.approx(0.3)
    assert hinf_norms(np.zeros((2, 0, 0)), np.zeros((2, 0, 1)), np.zeros((2, 1, 0)), [[2.0]]).tolist() == [2.0, 2.0]


def test_a_sweep_would_miss_these_peaks():
    """The lightly damped family is a real test: a 300-point log sweep is > 1e-3 low on some samples."""
    rng = np.random.default_rng(7)
    systems = [lightly_damped(rng, 4, 2, 2, False) for _ in range(100)]
    A, B, C, D = (np.stack([s[i] for s in systems]) for i in range(4))
    exact = hinf_norms(A, B, C, D)
    w = np.geomspace(0.005, 2000, 300)
    sweep = np.array([np.max([np.linalg.svd(c @ np.linalg.solve(1j * x * np.eye(4) - a, b) + d, compute_uv=False)[0]
                              for x in w]) for a, b, c, d in systems])
    assert np.all(sweep <= exact * (1 + 1e-9))
    assert np.mean(sweep < exact * (1 - 1e-3)) > 0.01
