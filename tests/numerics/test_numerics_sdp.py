"""The Schur-complement interior-point method (fdi_cli.numerics.sdp) against its promises: the optimum of LMI
problems (the H∞ norm by the Bounded Real Lemma, Ding 2008 Lemma 7.8 — an exact value independent of any solver; and
random polytopic BRL problems with equality and inequality rows, compared with Clarabel), the cvxpy layout of the
PSD triangles, and clear failures (infeasible, too large, not an LMI) that let numerics.lmi.solve fall back."""

import numpy as np
import pytest

cp = pytest.importorskip("cvxpy")

from fdi_cli.errors import NumericsError  # noqa: E402
from fdi_cli.numerics import sdp  # noqa: E402
from fdi_cli.numerics.lmi import IPM, solve  # noqa: E402
from fdi_cli.numerics.norms import hinf_norm  # noqa: E402
from fdi_cli.numerics.statespace import SS  # noqa: E402


def _stable(rng, n, margin=0.3):
    A = rng.standard_normal((n, n))
    return A - (np.max(np.linalg.eigvals(A).real) + margin) * np.eye(n)


def _brl(As, B, C, D, P, g):
    n, k, p = B.shape[0], B.shape[1], C.shape[0]
    out = []
    for A in As:
        M = cp.bmat([[A.T @ P + P @ A, P @ B, C.T], [B.T @ P, -g * np.eye(k), D.T], [C, D, -g * np.eye(p)]])
        out.append((M + M.T) / 2 << -1e-9 * np.eye(n + k + p))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_bounded_real_lemma_optimum_is_the_hinf_norm(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    A, B, C = _stable(rng, n), rng.standard_normal((n, 2)), rng.standard_normal((2, n))
    D = 0.2 * rng.standard_normal((2, 2))
    P, g = cp.Variable((n, n), symmetric=True), cp.Variable()
    prob = cp.Problem(cp.Minimize(g), [P >> 1e-9 * np.eye(n)] + _brl([A], B, C, D, P, g))
    sdp.solve_problem(prob)
    assert prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    assert prob.value == pytest.approx(hinf_norm(SS(A, B, C, D, None)), rel=1e-5)
    assert np.linalg.eigvalsh(P.value)[0] > 0


def test_polytopic_lmis_with_equality_and_inequality_rows_agree_with_clarabel():
    rng = np.random.default_rng(7)
    worst, compared = 0.0, 0
    for _ in range(12):
        n, nv = int(rng.integers(2, 6)), int(rng.integers(1, 4))
        A = _stable(rng, n)
        As = [A + 0.1 * rng.standard_normal((n, n)) for _ in range(nv)]
        B, C, D = rng.standard_normal((n, 2)), rng.standard_normal((2, n)), 0.3 * rng.standard_normal((2, 2))
        P, g, t = cp.Variable((n, n), symmetric=True), cp.Variable(), cp.Variable(2)
        cons = [P >> 1e-7 * np.eye(n), t >= 0, cp.sum(t) == g, t[0] <= 2 * t[1]] + _brl(As, B, C, D, P, g)
        prob = cp.Problem(cp.Minimize(g + 0.01 * cp.trace(P)), cons)
        prob.solve(solver="CLARABEL")
        if prob.status != cp.OPTIMAL:  # the random vertices may have no common P: nothing to compare
            continue
        ref = prob.value
        sdp.solve_problem(prob)
        worst = max(worst, abs(prob.value - ref) / abs(ref))
        compared += 1
    assert compared >= 10  # 11 of the 12 have a common P (Clarabel optimal)
    assert worst < 1e-6


def test_infeasible_lmi_is_reported_and_the_next_solver_is_tried():
    P = cp.Variable((2, 2), symmetric=True)
    cons = [P >> np.eye(2), cp.trace(P) <= 1]  # trace ≥ 2 is forced
    with pytest.raises(NumericsError, match="interior-point method"):
        sdp.solve_problem(cp.Problem(cp.Minimize(P[0, 1]), cons))
    with pytest.raises(NumericsError) as err:
        solve(cp.Minimize(P[0, 1]), cons, solvers=(IPM, "CLARABEL"), what="test LMI")
    assert "IPM: error: NumericsError: interior-point method" in str(err.value) and "CLARABEL: infeasible" in str(err.value)


def test_off_diagonal_layout_matches_cvxpy():
    """A problem decided by an off-diagonal entry: max X₁₂ s.t. X ⪰ 0, X₁₁ = 1, X₂₂ = 4 has X₁₂ = 2."""
    X = cp.Variable((2, 2), symmetric=True)
    prob = cp.Problem(cp.Maximize(X[0, 1]), [X >> 0, X[0, 0] == 1, X[1, 1] == 4])
    sdp.solve_problem(prob)
    assert X.value[0, 1] == pytest.approx(2.0, rel=1e-6)


def _blas_threads():
    from threadpoolctl import threadpool_info

    return {i["filepath"]: i["num_threads"] for i in threadpool_info()
            if i["user_api"] == "blas" and i.get("threading_layer") != "disabled"}  # SCS's is built single-threaded


def test_the_iteration_sets_the_blas_threads_of_libraries_loaded_before_the_variable(monkeypatch):
    """numpy loaded with two BLAS threads, then the solver called: its iteration runs one thread (the default, or
    what OPENBLAS_NUM_THREADS says, sdp.blas_limited), the caller's count is restored after it, and the optimum is the
    H∞ norm."""
    from threadpoolctl import threadpool_limits

    seen = []
    newton = sdp._NewtonSystem

    def recording(*args):
        seen.append(_blas_threads())
        return newton(*args)

    monkeypatch.setattr(sdp, "_NewtonSystem", recording)
    rng = np.random.default_rng(0)
    A, B, C, D = _stable(rng, 3), rng.standard_normal((3, 1)), rng.standard_normal((1, 3)), np.zeros((1, 1))
    P, g = cp.Variable((3, 3), symmetric=True), cp.Variable()
    prob = cp.Problem(cp.Minimize(g), [P >> 1e-9 * np.eye(3)] + _brl([A], B, C, D, P, g))
    for v in sdp.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    for value, before, expected in ((None, 2, 1), ("2", 1, 2), ("many", 2, 1)):
        if value is not None:
            monkeypatch.setenv("OPENBLAS_NUM_THREADS", value)
        seen.clear()
        with threadpool_limits(before, user_api="blas"):
            assert set(_blas_threads().values()) == {before}
            sdp.solve_problem(prob)
            assert set(_blas_threads().values()) == {before}  # no side effect on the caller's process
        assert seen and all(set(s.values()) == {expected} for s in seen), (value, seen[0])
        assert prob.value == pytest.approx(hinf_norm(SS(A, B, C, D)), rel=1e-5)


def test_declines_problems_it_does_not_handle(monkeypatch):
    x = cp.Variable(3)
    with pytest.raises(ValueError, match="not an LMI problem"):
        sdp.solve_problem(cp.Problem(cp.Minimize(cp.norm(x, 2)), [x[0] == 1]))
    P = cp.Variable((4, 4), symmetric=True)
    monkeypatch.setattr(sdp, "MAX_TENSOR_ENTRIES", 10)
    with pytest.raises(NumericsError, match="TooLarge"):
        sdp.solve_problem(cp.Problem(cp.Minimize(cp.trace(P)), [P >> np.eye(4)]))


def test_a_too_large_affine_lmi_is_refused_with_its_size(monkeypatch):
    """The refusal names the LMI's rows, blocks and unknowns and the limit (no solve is begun)."""
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import IPM, solve

    monkeypatch.setattr(sdp, "MAX_TENSOR_ENTRIES", 100)
    P = af.Variable((4, 4), symmetric=True)
    with pytest.raises(NumericsError, match=r"LMI of 8 rows in 2 blocks \(largest 4\) with 10 unknowns needs 640 "
                                            r"dense coefficient entries, beyond the interior-point method's 100"):
        solve(af.Minimize(af.trace(P)), [P >> np.eye(4), P << 10 * np.eye(4)], solvers=(IPM,))


def test_verify_definite_names_the_relation_once():
    """A name that carries its relation ("P1 ≻ 0") is not given it twice in the failure message."""
    from fdi_cli.numerics.lmi import verify_definite

    for name, sign, M in (("P1 ≻ 0", 1, -np.eye(2)), ("Lyapunov LMI", -1, np.eye(2))):
        with pytest.raises(NumericsError) as exc:
            verify_definite(M, name, sign)
        rel = "≻ 0" if sign > 0 else "≺ 0"
        assert str(exc.value).count(rel) == 1 and f"{name.removesuffix(' ' + rel)} {rel} does not hold" in str(exc.value)
