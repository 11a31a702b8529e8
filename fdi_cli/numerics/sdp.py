"""A primal–dual interior-point method for LMI problems whose cost grows with the unknowns.

Solves the conic problem in the form cvxpy hands to Clarabel::

    min cᵀx   s.t.   A x + s = b,   s ∈ {0}^z × ℝ₊^l × S₊^{n_1} × … × S₊^{n_p}

(a PSD block of s is the upper triangle of a symmetric matrix, column by column, off-diagonal entries scaled by √2)
by the infeasible-start path-following method with Nesterov–Todd scaling and Mehrotra's predictor–corrector
(Todd, Toh & Tütüncü 1998, "On the Nesterov–Todd direction in semidefinite programming"; the scaling matrix R with
Rᵀ Z R = R⁻¹ S R⁻ᵀ = Λ as in Vandenberghe 2010, "The CVXOPT linear and quadratic cone program solvers", §4.4). Each
Newton system is reduced to the m × m Schur complement M_ij = Σ_k ⟨R_k⁻¹ A_ki R_k⁻ᵀ, R_k⁻¹ A_kj R_k⁻ᵀ⟩ (Jacobi-scaled
before its Cholesky factorisation, one step of iterative refinement), so an iteration costs O(Σ_k (m_k² n_k² +
m_k n_k³) + m³) flops in dense BLAS, m_k the unknowns block k depends on (:func:`solve_blocks` keeps per block only
those: the vertex matrices P_i of a parameter-dependent certificate enter their own blocks only). A sparse KKT solver (Clarabel) factors dense blocks of the squared cone dimension instead. Measured
(bench/lmi_uncertain.py, part 1, one thread): the full-P analysis LMI of Ch. 8 at n = 8 with 8 vertices (301 unknowns,
8 blocks of 31 rows and P of 24) takes 1.75 s against 19.7 s with Clarabel, at n = 10 with 7 vertices (466 unknowns)
5.7 s against 32.9 s, with the same γ to 1e-6.

It does not detect infeasibility: a problem that does not converge ends with status ``InsufficientProgress``,
``MaxIterations`` or ``NumericalError``, and :func:`fdi_cli.numerics.lmi.solve` then tries the next solver. Every
result is re-verified by the caller anyway (the LMI layer's eigenvalue checks).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as la

from fdi_cli.errors import NumericsError

#: relative primal/dual residual and duality gap of a solved problem
TOL = 1e-8
#: the same for "AlmostSolved": the best iterate, kept when the Schur complement becomes too ill-conditioned to go on
#: (Clarabel's "AlmostSolved" allows 1e-4 in the residuals and 5e-5 in the gap)
TOL_INACCURATE = 1e-5
#: the same for "Inaccurate": the best iterate when the iteration stalls or diverges before TOL_INACCURATE (a point
#: for the caller's re-verification: its objective is within about this relative gap of the optimum)
TOL_LOOSE = 1e-3
#: the iteration ends when the largest relative residual or gap grows to this multiple of its minimum (diverging)
DIVERGED = 1e3
MAX_ITER = 100
#: the coefficient tensors (Σ_k m_k n_k² numbers, held twice) must stay below this count, else the problem is
#: declined (status ``TooLarge``) and left to the sparse solvers
MAX_TENSOR_ENTRIES = 2e7
#: the iteration ends with the best iterate ("AlmostSolved") once that is below TOL_INACCURATE and this many further
#: iterations have not improved on it: near the optimum the residuals reach the accuracy floor of the Schur complement
#: (measured on the Ch. 8 analysis LMIs: about 1e-7, then they grow again while the STALL window runs out, a quarter
#: of the iterations)
PLATEAU = 3
#: fraction of the step to the boundary of the cone
STEP = 0.99
#: the iteration ends (no convergence: infeasible, unbounded or ill-posed; or the best accuracy reached) when the
#: largest of the relative residuals and gap has not fallen below half its earlier minimum in this many iterations
STALL = 10


@dataclass
class ConicSolution:
    """Result in the fields that cvxpy's Clarabel interface reads (``invert``): x, z (dual, same layout as s), s,
    status (Clarabel's names), obj_val, iterations, solve_time."""

    x: np.ndarray | None
    z: np.ndarray | None
    s: np.ndarray | None
    status: str
    obj_val: float
    iterations: int
    solve_time: float


@lru_cache(maxsize=64)
def _triangle(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle of an n × n matrix, column by column, and the svec weights."""
    j, i = np.nonzero(np.tril(np.ones((n, n))))  # (j, i) with i ≤ j, ordered by j, then i
    return i, j, np.where(i == j, 1.0, np.sqrt(2.0))


def _smat_columns(rows: np.ndarray, n: int) -> np.ndarray:
    """The d × m rows of one PSD block (d = n(n+1)/2) as m symmetric n × n matrices, shape (m, n, n)."""
    i, j, w = _triangle(n)
    vals = (rows / w[:, None]).T
    out = np.zeros((rows.shape[1], n, n))
    out[:, i, j] = vals
    out[:, j, i] = vals
    return out


def _svec(M: np.ndarray) -> np.ndarray:
    i, j, w = _triangle(M.shape[0])
    return M[i, j] * w


def svec_columns(Fk: np.ndarray, order: str = "upper-columns") -> np.ndarray:
    """The symmetric matrices Fk (k × n × n) as the k columns of their scaled triangle vectors (off-diagonal
    entries × √2): ``upper-columns`` the upper triangle column by column (the layout of :func:`solve_conic` and
    Clarabel), ``upper-rows`` row by row (SCS's lower triangle by columns)."""
    n = Fk.shape[1]
    if order == "upper-columns":
        i, j, w = _triangle(n)
    else:
        i, j = np.nonzero(np.triu(np.ones((n, n))))
        w = np.where(i == j, 1.0, np.sqrt(2.0))
    return (Fk[:, i, j] * w).T


def _block_index(idx: np.ndarray):
    """The index of the rows and columns ``idx`` of the Schur complement: slices when ``idx`` is a range (a
    variable's unknowns are numbered consecutively; ``np.ix_`` would copy the block twice)."""
    if idx.size and idx[-1] - idx[0] == idx.size - 1 and np.all(np.diff(idx) == 1):
        sl = slice(int(idx[0]), int(idx[-1]) + 1)
        return sl, sl
    return np.ix_(idx, idx)


def _step_to_boundary(lam: np.ndarray, D: np.ndarray) -> float:
    """Largest α with diag(λ) + α D ⪰ 0 (a PSD block in the scaled coordinates) or λ + α d ≥ 0 (a vector)."""
    if D.ndim == 1:
        neg = D < 0
        return float(np.min(-lam[neg] / D[neg])) if neg.any() else np.inf
    r = 1 / np.sqrt(lam)
    e = np.linalg.eigvalsh(r[:, None] * D * r[None, :])[0]
    return -1 / e if e < 0 else np.inf


def dense_entries(unknowns: int, psd) -> int:
    """The dense coefficient entries (held twice) of a problem with ``unknowns`` unknowns and PSD blocks of the sizes
    ``psd`` when every block depends on every unknown."""
    return 2 * unknowns * sum(int(n) ** 2 for n in psd)


def too_large(unknowns: int, psd) -> bool:
    """Whether :func:`solve_conic` declines a problem with ``unknowns`` unknowns and PSD blocks of the sizes ``psd``
    (status ``TooLarge``: its dense coefficient tensors would exceed MAX_TENSOR_ENTRIES)."""
    return dense_entries(unknowns, psd) > MAX_TENSOR_ENTRIES


def solve_conic(c, A, b, zero: int, nonneg: int, psd, tol: float = TOL, max_iter: int = MAX_ITER,
                deadline=None) -> ConicSolution:
    """min cᵀx s.t. A x + s = b, s in the cone described by (zero, nonneg, psd = [n_1, …]); see the module docstring.

    ``A`` may be a scipy sparse matrix. Returns a :class:`ConicSolution` with status ``Solved`` (residuals and gap
    below ``tol``), ``AlmostSolved`` (below TOL_INACCURATE when the iteration had to stop), ``InsufficientProgress``
    (see STALL), ``MaxIterations``, ``NumericalError`` (a scaling or Schur complement lost definiteness),
    ``TooLarge`` (see MAX_TENSOR_ENTRIES), ``Unsupported`` (no unknowns, or no inequality cone) or ``TimeLimit``
    (``deadline`` passed, :func:`solve_blocks`).
    """
    t0 = time.perf_counter()
    A = A.tocsr() if hasattr(A, "tocsr") else np.asarray(A, float)
    c, b = np.asarray(c, float), np.asarray(b, float)
    m = A.shape[1]
    psd = [int(n) for n in psd]
    if m == 0 or not (psd or nonneg):
        return ConicSolution(None, None, None, "Unsupported", np.nan, 0, time.perf_counter() - t0)

    def dense(rows):
        block = A[rows]
        return np.asarray(block.todense()) if hasattr(block, "todense") else block

    F, G, r0 = [], [], zero + nonneg  # per PSD block: the unknowns it depends on, their matrices, the constant
    for n in psd:
        d = n * (n + 1) // 2
        rows = dense(slice(r0, r0 + d))
        idx = np.flatnonzero(np.any(rows != 0, axis=0))
        F.append((idx, _smat_columns(rows[:, idx], n)))
        G.append(_smat_columns(b[r0:r0 + d, None], n)[0])
        r0 += d
    return solve_blocks(c, dense(slice(0, zero)), b[:zero], dense(slice(zero, zero + nonneg)),
                        b[zero:zero + nonneg], F, G, tol, max_iter, t0, deadline)


#: environment variables that set the number of BLAS threads, the first one set wins (see :func:`blas_limited`)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_threads() -> int:
    """The number of BLAS threads for fdi's numerics: the first of BLAS_THREAD_VARIABLES that is set to a positive
    integer, else 1 (the CLI sets OPENBLAS_NUM_THREADS=1 unless the user did)."""
    for v in BLAS_THREAD_VARIABLES:
        value = os.environ.get(v, "").strip()
        if value.isdigit() and int(value) > 0:
            return int(value)
    return 1


def blas_limited(solve):
    """``solve`` run with the BLAS libraries loaded now at :func:`blas_threads` threads (one unless the user chose),
    their former counts restored afterwards: the variable alone acts only on the libraries loaded after it was set,
    and numpy's may have been loaded before (a Python caller that imports numpy, then fdi_cli). The iteration is many
    small products and factorisations (blocks of tens of rows), for which OpenBLAS threads cost far more than they
    gain. Measured (bench/blas_threads.py) on the Ch. 8 reference-model design of a 3-state plant with 3 vertices
    (``refmodel-polytopic``, defaults) called from Python with numpy loaded at two threads, on two busy cores:
    36–45 s CPU (wall over 60 s, the time limit reached) at two threads against 3.5 s at one, the same γ."""
    import functools

    @functools.wraps(solve)
    def limited(*args, **kwargs):
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=blas_threads(), user_api="blas"):
            return solve(*args, **kwargs)

    return limited


def blocks_too_large(F) -> bool:
    """Whether the coefficient tensors of the PSD blocks ``F`` = [(idx_k, F_k)] exceed MAX_TENSOR_ENTRIES (held
    twice: F_k and its scaled copy)."""
    return 2 * sum(Fk.size for _, Fk in F) > MAX_TENSOR_ENTRIES


def size_refusal(unknowns: int, sizes, entries: float) -> str:
    """Why :func:`solve_blocks` declines an LMI (status ``TooLarge``), with the numbers: its rows, blocks (``sizes``)
    and unknowns and its dense coefficient ``entries`` against MAX_TENSOR_ENTRIES."""
    sizes = [int(n) for n in sizes]
    return (f"TooLarge: an LMI of {sum(sizes)} rows in {len(sizes)} blocks (largest {max(sizes, default=0)}) with "
            f"{unknowns} unknowns needs {entries:.3g} dense coefficient entries, beyond the interior-point "
            f"method's {MAX_TENSOR_ENTRIES:.3g}")


@np.errstate(over="ignore", invalid="ignore")  # a diverging (infeasible) run ends by the checks below
@blas_limited
def solve_blocks(c, Aeq, beq, Al, bl, F, G, tol: float = TOL, max_iter: int = MAX_ITER,
                 t0: float | None = None, deadline=None) -> ConicSolution:
    """min cᵀx s.t. Aeq x = beq, Al x ≤ bl and S_k = G_k − Σ_j x[idx_k[j]] F_k[j] ⪰ 0 per PSD block (``F`` =
    [(idx_k, F_k)], F_k of shape (len(idx_k), n_k, n_k): each block holds the coefficient matrices of the unknowns
    it depends on only, so the Schur complement is assembled block-sparse). The statuses of :func:`solve_conic`,
    and ``TimeLimit`` (no point) when ``deadline`` (a :class:`fdi_cli.numerics.deadline.Deadline`) has passed at
    the start of an iteration; the dual ``z`` of the solution is laid out as the slack of :func:`solve_conic`
    (zero, nonneg, svec blocks). It runs at :func:`blas_threads` BLAS threads (:func:`blas_limited`)."""
    t0 = time.perf_counter() if t0 is None else t0
    c = np.asarray(c, float)
    m = c.size

    def fail(status, it=0):
        return ConicSolution(None, None, None, status, np.nan, it, time.perf_counter() - t0)

    if m == 0 or not (F or Al.shape[0]):
        return fail("Unsupported")
    if blocks_too_large(F):
        return fail("TooLarge")
    nonneg = Al.shape[0]
    nu = nonneg + sum(Gk.shape[0] for Gk in G)
    K = range(len(F))
    x, y, zl, Z, sl, S = _initial_point(c, beq, bl, Aeq, Al, F, G)
    nb = 1 + np.sqrt(beq @ beq + bl @ bl + sum(np.vdot(Gk, Gk) for Gk in G))
    nc = 1 + np.linalg.norm(c)
    best, err, stalled = None, [], False
    for it in range(max_iter):
        if deadline is not None and deadline.passed():
            return fail("TimeLimit", it)
        Rp = [S[k] + np.tensordot(x[F[k][0]], F[k][1], 1) - G[k] for k in K]
        rl = sl + Al @ x - bl
        re = Aeq @ x - beq
        rd = c + Aeq.T @ y + Al.T @ zl
        for (idx, Fk), Zk in zip(F, Z):
            rd[idx] += Fk.reshape(idx.size, -1) @ Zk.ravel()
        gap = sum(np.vdot(S[k], Z[k]) for k in K) + sl @ zl
        mu = gap / nu
        pres = np.sqrt(sum(np.vdot(R, R) for R in Rp) + rl @ rl + re @ re) / nb
        dres = np.linalg.norm(rd) / nc
        pobj = c @ x
        dobj = -(beq @ y + bl @ zl + sum(np.vdot(G[k], Z[k]) for k in K))
        rgap = abs(pobj - dobj) / (1 + abs(pobj))
        err.append(max(pres, dres, rgap))
        if not np.isfinite(err[-1]):
            break
        if err[-1] < tol:
            return _solution(x, y, zl, Z, sl, S, "Solved", pobj, it, t0)
        if err[-1] < TOL_LOOSE and (best is None or err[-1] < best[0]):
            best = (err[-1], x.copy(), y.copy(), zl.copy(), [z.copy() for z in Z], sl.copy(), [s.copy() for s in S],
                    pobj)
        if best is not None and best[0] < TOL_INACCURATE and min(err[-PLATEAU:]) > best[0]:
            break
        if len(err) > 2 * STALL and min(err[-STALL:]) > 0.5 * min(err[:-STALL]) or err[-1] > DIVERGED * min(err):
            stalled = True
            break
        try:
            nt = _NewtonSystem(S, Z, sl, zl, F, Al, Aeq, Rp, rl, re, rd)
            aff = nt.direction([-np.diag(lk ** 2) for lk in nt.lam], -nt.laml ** 2)  # predictor (σ = 0)
            a = nt.max_step(*aff[2:])
            gap_a = (sum(np.vdot(np.diag(lk) + a * dS, np.diag(lk) + a * dZ) for lk, dS, dZ in zip(nt.lam, *aff[2:4]))
                     + (nt.laml + a * aff[4]) @ (nt.laml + a * aff[5]))
            sigma = min(1.0, (gap_a / gap) ** 3)
            eta = [sigma * mu * np.eye(lk.size) - np.diag(lk ** 2) - (dS @ dZ + dZ @ dS) / 2
                   for lk, dS, dZ in zip(nt.lam, *aff[2:4])]
            dx, dy, dS, dZ, dsl, dzl = nt.direction(eta, sigma * mu - nt.laml ** 2 - aff[4] * aff[5])  # corrector
        except np.linalg.LinAlgError:
            break
        a = STEP * nt.max_step(dS, dZ, dsl, dzl)
        x, y = x + a * dx, y + a * dy
        for k in K:
            S[k] = S[k] + a * (nt.R[k] @ dS[k] @ nt.R[k].T)
            Z[k] = Z[k] + a * (nt.Ri[k].T @ dZ[k] @ nt.Ri[k])
            S[k], Z[k] = (S[k] + S[k].T) / 2, (Z[k] + Z[k].T) / 2
        sl, zl = sl + a * dsl * nt.dl, zl + a * dzl / nt.dl
    else:
        it = max_iter
    if best is not None:
        return _solution(*best[1:7], "AlmostSolved" if best[0] < TOL_INACCURATE else "Inaccurate", best[7], it, t0)
    return fail("InsufficientProgress" if stalled else "MaxIterations" if it == max_iter else "NumericalError", it)


class _NewtonSystem:
    """The Newton system of one iteration, in the Nesterov–Todd scaled coordinates: per PSD block R with
    R⁻¹ S R⁻ᵀ = Rᵀ Z R = diag(λ) (from the Cholesky factors of S and Z and one SVD), the scaled coefficient matrices
    F̃_i = R⁻¹ F_i R⁻ᵀ, and the Cholesky factor of the Schur complement M = Σ_k F̃_kᵀ F̃_k (+ the nonnegative rows),
    each block adding to the rows and columns of the unknowns it depends on only.
    Raises LinAlgError when a scaling or M is not positive definite."""

    def __init__(self, S, Z, sl, zl, F, Al, Aeq, Rp, rl, re, rd):
        m = rd.size
        self.R, self.Ri, self.lam, self.Ft = [], [], [], []
        M = np.zeros((m, m))
        for Sk, Zk, (idx, Fk) in zip(S, Z, F):
            Ls, Lz = np.linalg.cholesky(Sk), np.linalg.cholesky(Zk)
            _, lk, Vt = np.linalg.svd(Lz.T @ Ls)
            Rik = (np.sqrt(lk)[:, None] * Vt) @ np.linalg.inv(Ls)
            Ftk = Rik @ Fk @ Rik.T
            flat = Ftk.reshape(idx.size, -1)
            M[_block_index(idx)] += flat @ flat.T
            self.R.append(Ls @ Vt.T / np.sqrt(lk))
            self.Ri.append(Rik)
            self.lam.append(lk)
            self.Ft.append((idx, Ftk))
        self.Rs = [Rik @ Rpk @ Rik.T for Rik, Rpk in zip(self.Ri, Rp)]  # the scaled primal residuals
        self.dl, self.laml = np.sqrt(sl / zl), np.sqrt(sl * zl)
        Alt = Al / self.dl[:, None]
        M += Alt.T @ Alt
        self.js = 1 / np.sqrt(np.maximum(np.diag(M), 1e-300))  # Jacobi scaling of M before its factorisation
        Ms = self.js[:, None] * M * self.js[None, :]
        Ms[np.diag_indices(m)] += 1e-14
        self.Lm = np.linalg.cholesky(Ms)
        self.M = M
        self.Al, self.Aeq, self.rl, self.re, self.rd = Al, Aeq, rl, re, rd
        self.Keq = Aeq @ self._msolve(Aeq.T) if Aeq.shape[0] else None

    def _msolve(self, v):
        """M⁻¹ v by the scaled Cholesky factor, with one step of iterative refinement."""
        def once(r):
            js = self.js if r.ndim == 1 else self.js[:, None]
            return js * la.cho_solve((self.Lm, True), js * r)
        u = once(v)
        return u + once(v - self.M @ u)

    def direction(self, eta, etal):
        """(dx, dy, ΔS̃, ΔZ̃, Δs̃_l, Δz̃_l) for the linearised complementarity Λ∘(ΔS̃ + ΔZ̃) = η per block (∘ the
        symmetrised product) and the residual equations."""
        T = [2 * e / (lk[:, None] + lk[None, :]) for e, lk in zip(eta, self.lam)]
        Tl = etal / self.laml
        rhs = -self.rd - self.Al.T @ ((Tl + self.rl / self.dl) / self.dl)
        for (idx, Ftk), Tk, Rsk in zip(self.Ft, T, self.Rs):
            rhs[idx] -= Ftk.reshape(idx.size, -1) @ (Tk + Rsk).ravel()
        if self.Keq is not None:
            dy = np.linalg.solve(self.Keq, self.Aeq @ self._msolve(rhs) + self.re)
            dx = self._msolve(rhs - self.Aeq.T @ dy)
        else:
            dy, dx = np.zeros(0), self._msolve(rhs)
        dS = [-Rsk - np.tensordot(dx[idx], Ftk, 1) for Rsk, (idx, Ftk) in zip(self.Rs, self.Ft)]
        dsl = (-self.rl - self.Al @ dx) / self.dl
        return dx, dy, dS, [Tk - dSk for Tk, dSk in zip(T, dS)], dsl, Tl - dsl

    def max_step(self, dS, dZ, dsl, dzl) -> float:
        """Largest step ≤ 1 that keeps S and Z (and s_l, z_l) in the cone (one step length for both)."""
        steps = [_step_to_boundary(lk, D) for lk, dSk, dZk in zip(self.lam, dS, dZ) for D in (dSk, dZk)]
        return min([1.0] + steps + [_step_to_boundary(self.laml, D) for D in (dsl, dzl)])


def _initial_point(c, beq, bl, Aeq, Al, F, G):
    """Least-squares starting point, shifted into the cone (as CVXOPT's ``conelp`` does): x̂ = argmin ‖A x − b‖,
    ŝ = b − A x̂ and ẑ = argmin ‖z‖ subject to Aᵀ z + c = 0, then ŝ + (1 + α) e when α = −min eig(ŝ) ≥ 0 (e: the
    identity of the cone), and the same for ẑ. Returns (x, y, z_l, Z, s_l, S)."""
    m = c.size
    AtA = Aeq.T @ Aeq + Al.T @ Al
    Atb = Aeq.T @ beq + Al.T @ bl
    for (idx, Fk), Gk in zip(F, G):
        flat = Fk.reshape(idx.size, -1)
        AtA[np.ix_(idx, idx)] += flat @ flat.T
        Atb[idx] += flat @ Gk.ravel()
    AtA[np.diag_indices(m)] += 1e-12 * max(1.0, float(np.max(np.diag(AtA))))
    x = np.linalg.solve(AtA, Atb)
    w = np.linalg.solve(AtA, -c)  # z = A w
    S = [Gk - np.tensordot(x[idx], Fk, 1) for (idx, Fk), Gk in zip(F, G)]
    Z = [np.tensordot(w[idx], Fk, 1) for idx, Fk in F]
    sl, zl = bl - Al @ x, Al @ w

    def shifted(vec, mats):
        alpha = max(([-float(np.min(vec))] if vec.size else []) + [-float(np.linalg.eigvalsh(M)[0]) for M in mats])
        if alpha < 0:
            return vec, mats
        return vec + 1 + alpha, [M + (1 + alpha) * np.eye(M.shape[0]) for M in mats]

    sl, S = shifted(sl, S)
    zl, Z = shifted(zl, Z)
    return x, Aeq @ w, zl, Z, sl, S


def _solution(x, y, zl, Z, sl, S, status, pobj, it, t0) -> ConicSolution:
    z = np.concatenate([y, zl] + [_svec(Zk) for Zk in Z])
    s = np.concatenate([np.zeros_like(y), sl] + [_svec(Sk) for Sk in S])
    return ConicSolution(x, z, s, status, float(pobj), it, time.perf_counter() - t0)


def solve_problem(prob, deadline=None) -> None:
    """Solve a cvxpy problem (an LMI problem: zero, nonnegative and PSD cones, linear objective) with
    :func:`solve_conic` (stopped at ``deadline``, see :func:`solve_blocks`) and load the result into it
    (``prob.status``, ``prob.value``, the variables' values).

    Raises ValueError when the problem has other cones or a quadratic objective, or when the method did not reach
    ``Solved`` / ``AlmostSolved`` (the status is named)."""
    import cvxpy as cp

    data, chain, inverse = prob.get_problem_data(cp.CLARABEL, solver_opts={})
    dims = data["dims"]
    if dims.soc or dims.exp or dims.p3d or getattr(dims, "pnd", None) or (data.get("P") is not None
                                                                          and data["P"].nnz):
        # programming error: fdi poses only LMIs
        raise ValueError("not an LMI problem (second-order, exponential or power cones, or a quadratic objective)")
    sol = solve_conic(data["c"], data["A"], data["b"], dims.zero, dims.nonneg, dims.psd, deadline=deadline)
    if sol.x is None:
        raise NumericsError(f"interior-point method: {sol.status} after {sol.iterations} iterations")
    prob.unpack_results(sol, chain, inverse)
