"""Normal rank, invariant zeros, balancing (digest P4.0, Ex 4.2, Ex 6.2, Ex 13.2)."""
import numpy as np
import pytest

from fdi_cli.numerics.balancing import balance
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.zeros import invariant_zeros, normal_rank, transmission_zeros

EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_B = np.array([[3.3973e4], [0], [0], [0], [0]])
EHSA_C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
EHSA_Ed = np.array([[0], [-1 / 7], [0], [0], [0]])
TANK_A = np.array([[-0.0085, 0, 0.0085], [0, -0.0195, 0.0084], [0.0085, 0.0084, -0.0169]])
TANK_B = np.array([[0.0065, 0], [0, 0.0065], [0, 0]])
LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_B = np.array([[0], [0], [-6.1343], [84.303]])


def test_ehsa_example_6_2_rosenbrock_ranks():
    Ef = np.hstack([EHSA_B, np.zeros((5, 2))])
    Ff = np.hstack([np.zeros((2, 1)), np.eye(2)])
    r_fd = normal_rank((EHSA_A, np.hstack([Ef, EHSA_Ed]), EHSA_C, np.hstack([Ff, np.zeros((2, 1))])))
    r_d = normal_rank((EHSA_A, EHSA_Ed, EHSA_C, np.zeros((2, 1))))
    assert (r_fd.rosenbrock_rank, r_d.rosenbrock_rank) == (7, 6)
    assert r_fd.kept_min > 1e3 * r_fd.tol  # the deciding gap is reported and clear
    assert r_fd.to_dict()["n"] == 5
    # the pitfall: the unscaled Rosenbrock matrix at the same kind of point gives a wrong rank
    p = 137.0 + 59.0j
    R = np.block([[EHSA_A - p * np.eye(5), np.hstack([Ef, EHSA_Ed])], [EHSA_C, np.hstack([Ff, np.zeros((2, 1))])]])
    sv = np.linalg.svd(R, compute_uv=False)
    assert int(np.sum(sv > 1e-9 * sv[0])) != 7


def test_three_tank_example_4_2_ranks():
    assert normal_rank((TANK_A, np.zeros((3, 3)), np.eye(3), np.eye(3))).rosenbrock_rank == 6
    assert normal_rank((TANK_A, TANK_B, np.eye(3), np.zeros((3, 2)))).rosenbrock_rank == 5


def test_theorem_4_3_counterexample_has_normal_rank_one():
    """Digest P4.7: G = [[1/p, 1/p²], [1/p², 1/p³]] has det ≡ 0."""
    A = np.array([[0, 1, 0], [0, 0, 0], [1, 0, 0.0]])
    E = np.array([[1, 0], [0, 1], [0, 0.0]])
    C = np.array([[1, 0, 0], [0, 0, 1.0]])
    assert normal_rank((A, E, C, np.zeros((2, 2)))).rank == 1


def test_lip100_transmission_zeros_example_13_2():
    Ef = np.hstack([np.zeros((4, 2)), LIP_B])
    Ff = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 0.0]])
    z = np.sort(invariant_zeros(LIP_A, Ef, np.eye(4)[:3], Ff).real)
    np.testing.assert_allclose(z, [-4.5654, 0.0, 4.3165], atol=2e-4)


def test_sensor_fault_zeros_vanish_after_minreal():
    """Digest P4.10 pitfall: (A, 0, C, I) has decoupling zeros at eig(A); minimal realisation none."""
    assert transmission_zeros(TANK_A, np.zeros((3, 3)), np.eye(3), np.eye(3)).size == 0


@pytest.mark.parametrize("seed", range(20))
def test_normal_rank_planted(seed):
    rng = np.random.default_rng(seed)
    n, m, k = int(rng.integers(1, 12)), int(rng.integers(1, 6)), int(rng.integers(1, 6))
    r = int(rng.integers(0, min(m, k) + 1))
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, r)) @ rng.standard_normal((r, k))  # rank G ≤ r via input combination
    D = np.zeros((m, k))
    nr = normal_rank(SS(A, B, rng.standard_normal((m, n)), D))
    assert nr.rank == min(r, n, m) if r else nr.rank == 0
    assert nr.rosenbrock_rank == nr.rank + n


def test_balance_is_similarity():
    A = np.array([[1.0, 1e6], [1e-6, 2.0]])
    Ab, Bb, Cb, t = balance(A, np.ones((2, 1)), np.ones((1, 2)))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(Ab)), np.sort(np.linalg.eigvals(A)))
    assert np.abs(Ab).max() < 1e3
    np.testing.assert_allclose(Cb @ Bb, np.ones((1, 2)) @ np.ones((2, 1)))
