"""The LMIs of the reference-model designs (Ding 2008, Alg. 8.2 and the rounds at fixed Lyapunov certificates): the
fixed-P syntheses are posed in the coordinates where the fixed P is the identity, so that the design round on the
pieces of the closed-loop multi-model polytope solves."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fdi_cli.design.robust.refmodel_lmis import _lyapunov_congruence


@pytest.mark.parametrize("discrete", [False, True])
def test_lyapunov_congruence_makes_the_fixed_p_the_identity(discrete):
    """T = blkdiag(P^(-1/2) per state block row, I): Tᵀ blkdiag(P, [P,] X) T = blkdiag(I, [I,] X), so a BRL matrix at
    P keeps its inertia (congruence) and reads as the BRL at P = I in the new state coordinates."""
    rng = np.random.default_rng(0)
    n, rest = 4, 3
    Q = rng.standard_normal((n, n))
    P = Q @ Q.T + 1e-3 * np.eye(n)  # κ(P) ~ 1e4
    states = 2 if discrete else 1
    T = _lyapunov_congruence(P, states * n + rest, discrete)
    X = rng.standard_normal((rest, rest))
    blocks = [P] * states + [X]
    M = np.zeros((states * n + rest,) * 2)
    r = 0
    for b in blocks:
        M[r:r + b.shape[0], r:r + b.shape[0]] = b
        r += b.shape[0]
    expect = np.zeros_like(M)
    expect[:states * n, :states * n] = np.eye(states * n)
    expect[states * n:, states * n:] = X
    assert np.allclose(T.T @ M @ T, expect, atol=1e-8)
    assert np.allclose(T[states * n:, :], np.eye(states * n + rest)[states * n:, :])


@pytest.mark.slow
def test_design_round_on_the_pieces_solves_on_the_closed_loop_models():
    """The closed-loop n = 6, 7-model polytope with the work budget raised (solve_budget: 20, the wall-clock cap out of
    reach): the rounds of (L, V) at the fixed certificates of the 4 pieces now solve (before, the IPM stalled and
    Clarabel failed on the badly scaled BRL at the pieces' P) and lower γ_ref below the pieces' analysis (measured
    0.010548 → 0.010371). Checked independently: the d → r gain of the exported generator composed with every model in
    its own coordinates stays below the certified γ (1 + 1e-6), every closed loop stable."""
    from test_robust_multimodel import _loop_gains, closed_loop_model_set

    from fdi_cli.design.registry import get_method

    plant, poly, _ = closed_loop_model_set(0)
    res = get_method("refmodel-polytopic").design(replace(plant, meta={**plant.meta, "uncertainty": poly}),
                                                  {"solve_budget": 20, "time_limit": 3600})
    c = res.checks
    hist = c["refinement"]
    pieces = [v for h, v in hist if "parameter-dependent analysis" in h]
    rounds = [v for h, v in hist if "fixed certificates of the pieces" in h]
    assert pieces and rounds, hist
    assert c["gamma_ref"] == pytest.approx(min(rounds)) and min(rounds) < pieces[0] * (1 - 1e-3)
    own = _loop_gains(plant, res.generator.system)
    assert all(ok for ok, _ in own)
    assert max(g for _, g in own) <= c["certified_gamma_dr"] * (1 + 1e-6)
