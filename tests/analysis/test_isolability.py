"""The stacked realisation of [G_ξ1 … G_ξl] (isolability, Ding 2008, Thm 4.2) with shared state blocks, and the
batched Markov-parameter ranks of the Thm 4.3 diagnostics."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import random_plant
from scipy.linalg import block_diag

from fdi_cli.analysis.channels import colnorm
from fdi_cli.analysis.detectability import fault_realisation
from fdi_cli.analysis.isolability import _stack_ranks, isolability, stacked_realisation
from fdi_cli.model.plant import Fault
from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.zeros import normal_rank, random_points


def _mixed_plant(seed: int, n: int = 5):
    """Three additive faults, a θ_B fault (shares A) and a θ_A fault (its own 2n states)."""
    rng = np.random.default_rng(seed)
    pl = random_plant(rng, n=n, m=4, ku=2, kd=1, kf=3)
    mult = (Fault("thB", "multiplicative", dB=rng.standard_normal((n, 2))),
            Fault("thA", "multiplicative", dA=rng.standard_normal((n, n))))
    return replace(pl, faults=pl.faults + mult)


def _G(A, B, C, D, p):
    return C @ np.linalg.solve(p * np.eye(A.shape[0]) - A, B) + D


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stacked_realisation_shares_the_plant_states(seed):
    pl = _mixed_plant(seed)
    A, E, C, F = stacked_realisation(pl, pl.faults)
    assert A.shape[0] == pl.n + 2 * pl.n  # additive and θ_B on the plant's n states, θ_A on its own 2n
    parts = [fault_realisation(pl, f) for f in pl.faults]
    for p in random_points(3, seed) * 2.0:
        want = np.hstack([_G(*part, p) for part in parts])  # each fault's own realisation, side by side
        got = _G(A, E, C, F, p)
        assert np.linalg.norm(got - want) <= 1e-10 * np.linalg.norm(want)


def test_stacked_realisation_of_additive_faults_has_n_states():
    pl = random_plant(np.random.default_rng(5), n=6, m=3, ku=2, kd=1, kf=3)
    A, E, C, F = stacked_realisation(pl, pl.faults)
    assert A.shape == (6, 6) and np.array_equal(E, pl.Ef) and np.array_equal(F, pl.Ff)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_isolability_rank_equals_the_block_diagonal_stack(seed):
    """The verdict's rank is that of the fully block-diagonal stack (l blocks, the former realisation)."""
    pl = _mixed_plant(seed) if seed % 2 else random_plant(np.random.default_rng(seed), n=4, m=3, ku=2, kd=1, kf=3)
    parts = [fault_realisation(pl, f) for f in pl.faults]
    full = (block_diag(*[q[0] for q in parts]), block_diag(*[q[1] for q in parts]),
            np.hstack([q[2] for q in parts]), np.hstack([q[3] for q in parts]))
    iso = isolability(pl)
    assert iso["rank_all"] == normal_rank(full, rtol=1e-9).rank
    assert iso["deciding"]["rank"] == iso["rank_all"]


def test_stack_ranks_equal_rank_info_one_by_one():
    rng = np.random.default_rng(7)
    Ms = rng.standard_normal((12, 6, 4))
    Ms[1] = 0.0                                     # zero matrix: rank 0
    Ms[2][:, 1] = 0.0                               # a zero column
    Ms[3][:, 3] = Ms[3][:, 0] + 1e-3 * Ms[3][:, 1]  # rank 4, but a near-dependent column
    Ms[4][:, 2:] = Ms[4][:, :2] @ rng.standard_normal((2, 2))  # rank 2
    Ms[5] *= 1e-12                                  # tiny but nonzero: scale-free rank 4
    want = [rank_info(colnorm(M), 1e-9).rank if np.any(M) else 0 for M in Ms]
    assert _stack_ranks(Ms, 1e-9) == want
    assert want[1] == 0 and want[2] == 3 and want[4] == 2 and want[5] == 4
