"""A light state-space system and the interconnections fdi needs.

:class:`SS` is an immutable (A, B, C, D) with a time domain (``ts=None`` continuous, else the
sampling time). It carries no names; channel bookkeeping is done by the callers with index slices.
Heavy libraries are not imported here so that the whole package stays cheap to import.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from fdi_cli.numerics.timedomain import TimeDomain

#: order and number of points from which :meth:`SS.freqresp` evaluates the resolvent on the Schur form
#: (one O(n³) reduction, then O(n²) per point instead of a dense O(n³) solve per point; both are
#: backward stable, the values agree to rounding)
SCHUR_RESOLVENT_ORDER = 40
SCHUR_RESOLVENT_POINTS = 16


@lru_cache(maxsize=8)
def _complex_schur(key: bytes, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, Z) of the complex Schur form of the n × n matrix whose bytes are ``key``: the channels of one
    composed system (R_d, each R_f, the report's curves) share A, reduced once."""
    from scipy.linalg import schur

    T, Z = schur(np.frombuffer(key, dtype=float).reshape(n, n), output="complex")
    T.flags.writeable = Z.flags.writeable = False  # shared by the cache
    return T, Z


@lru_cache(maxsize=32)
def _eigenvalues(key: bytes, n: int) -> np.ndarray:
    """The eigenvalues of the n × n matrix whose bytes are ``key`` (LAPACK geev, as ``numpy.linalg.eigvals``)."""
    ev = np.linalg.eigvals(np.frombuffer(key, dtype=float).reshape(n, n))
    ev.flags.writeable = False  # shared by the cache
    return ev


def eigenvalues(A) -> np.ndarray:
    """``numpy.linalg.eigvals(A)`` of a real square matrix, computed once per matrix content: the poles of one
    composed system are asked for by every channel cut from it (R_d, each R_f, stability, the frequency grid),
    and identical bytes give the identical LAPACK result, so the cache changes no value.

    Parameters
    ----------
    A : (n, n) array_like
        Real.

    Returns
    -------
    ndarray (n,)
        Complex eigenvalues, a fresh (writeable) array.
    """
    A = np.ascontiguousarray(A, dtype=float)
    n = A.shape[0] if A.size else 0
    if n == 0:
        return np.zeros(0, dtype=complex)
    return _eigenvalues(A.tobytes(), n).copy()


def shared_freqresp(system: SS, points) -> np.ndarray:
    """:meth:`SS.freqresp` of ``system`` at ``points``, computed once per content of (A, B, C, D, ts, points):
    the relative transfers of one generator (R_u, R_d, each R_f, before and after its scaling) read the same
    plant and generator responses at the same test points. The cached value is the one :meth:`SS.freqresp`
    returns, so the cache changes no value.

    Parameters
    ----------
    system : SS
    points : (P,) complex array_like

    Returns
    -------
    ndarray (P, ny, nu)
        Read-only (shared by the cache).
    """
    points = np.ascontiguousarray(np.atleast_1d(points), dtype=complex)
    mats = [np.ascontiguousarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D)]
    return _shared_freqresp(tuple(m.shape for m in mats), tuple(m.tobytes() for m in mats), system.ts,
                            points.tobytes())


@lru_cache(maxsize=16)
def _shared_freqresp(shapes: tuple, blobs: tuple, ts, points: bytes) -> np.ndarray:
    A, B, C, D = (np.frombuffer(b, dtype=float).reshape(s) for s, b in zip(shapes, blobs))
    G = SS(A, B, C, D, ts).freqresp(np.frombuffer(points, dtype=complex))
    G.flags.writeable = False
    return G


def schur_resolvent(A, B, C, points) -> np.ndarray:
    """C (pI − A)⁻¹ B at the complex ``points`` from the complex Schur form A = Z T Zᴴ: one O(n³)
    reduction, then a triangular back substitution vectorised over the points (O(n²·k) each).

    Parameters
    ----------
    A : (n, n) array
    B : (n, k) array
    C : (m, n) array
    points : (P,) complex array

    Returns
    -------
    ndarray (P, m, k)
        inf where a point is an eigenvalue of T (a pole of the realisation).
    """
    A = np.ascontiguousarray(A, dtype=float)
    n = A.shape[0]
    T, Z = _complex_schur(A.tobytes(), n)
    Y = Z.conj().T @ np.asarray(B, float)
    k, P = Y.shape[1], points.size
    X = np.empty((n, k, P), dtype=complex)  # x_i for every input column and point, contiguous per i
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(n - 1, -1, -1):  # (pI − T) x = y: x_i = (y_i + Σ_{j>i} t_ij x_j) / (p − t_ii)
            acc = Y[i][:, None] + (T[i, i + 1:] @ X[i + 1:].reshape(n - i - 1, k * P)).reshape(k, P)
            X[i] = acc / (points - T[i, i])[None, :]
    G = np.einsum("mn,nkp->pmk", np.asarray(C, float) @ Z, X)
    G[~np.all(np.isfinite(G.reshape(points.size, -1)), axis=1)] = np.inf
    return G


@dataclass(frozen=True)
class SS:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    ts: float | None = None  # None: continuous time

    def __post_init__(self):
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = A.shape[0] if A.size else 0
        B = np.asarray(self.B, dtype=float).reshape(n, -1) if n else np.asarray(self.B, dtype=float)
        C = np.asarray(self.C, dtype=float)
        D = np.atleast_2d(np.asarray(self.D, dtype=float))
        if A.size == 0:
            A = np.zeros((0, 0))
            B = np.zeros((0, D.shape[1]))
            C = np.zeros((D.shape[0], 0))
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B.reshape(A.shape[0], D.shape[1]))
        object.__setattr__(self, "C", C.reshape(D.shape[0], A.shape[0]))
        object.__setattr__(self, "D", D)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.D.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.D.shape[0]

    @property
    def discrete(self) -> bool:
        return self.ts is not None

    @property
    def domain(self) -> TimeDomain:
        """The time domain (stability, boundary, frequency points, Lyapunov equation, sampling)."""
        return TimeDomain(self.ts)

    def c2d(self, ts: float) -> SS:
        """Zero-order-hold discretisation of all inputs at ``ts`` (exact for inputs held over each sample);
        a discrete system is returned as it is (:meth:`TimeDomain.c2d`).

        Parameters
        ----------
        ts : float
            Sampling time [s].

        Returns
        -------
        SS
            The same sizes, discrete with sampling time ``ts`` (or its own).
        """
        if self.discrete:
            return self
        Ad, Bd = self.domain.c2d(self.A, self.B, ts)
        return SS(Ad, Bd, self.C, self.D, ts)

    def in_domain(self, target: TimeDomain) -> SS:
        """The system in the domain ``target``: ZOH-sampled at target.ts when it is continuous and ``target``
        discrete, itself otherwise (:meth:`TimeDomain.sampling_to`).

        Parameters
        ----------
        target : TimeDomain
            E.g. the domain of the generator the system is composed with.

        Returns
        -------
        SS

        Raises
        ------
        ValueError
            A discrete system and a continuous target (programming error).
        """
        ts = self.domain.sampling_to(target)
        return self if ts is None else self.c2d(ts)

    def poles(self) -> np.ndarray:
        return eigenvalues(self.A)

    def is_stable(self) -> bool:
        """Asymptotic stability of the realisation (:func:`fdi_cli.numerics.stability.is_stable`)."""
        return self.domain.is_stable(self.poles())

    def columns(self, idx) -> SS:
        """The subsystem from a subset of the inputs."""
        return SS(self.A, self.B[:, idx], self.C, self.D[:, idx], self.ts)

    def rows(self, idx) -> SS:
        """The subsystem to a subset of the outputs."""
        return SS(self.A, self.B, self.C[idx, :], self.D[idx, :], self.ts)

    def freqresp(self, points: np.ndarray) -> np.ndarray:
        """G(p) at complex points p (s for continuous, z for discrete); shape (len(p), ny, nu).

        One batched linear solve (pI − A)⁻¹ B, or :func:`schur_resolvent` for many points on a large
        realisation; a point that is a pole of the realisation gives inf.
        """
        points = np.atleast_1d(np.asarray(points, dtype=complex))
        ny, nu = self.D.shape
        out = np.empty((points.size, ny, nu), dtype=complex)
        out[:] = self.D
        if self.n >= SCHUR_RESOLVENT_ORDER and points.size >= SCHUR_RESOLVENT_POINTS:
            out += schur_resolvent(self.A, self.B, self.C, points)
        elif self.n:
            eye = np.eye(self.n)
            M = points[:, None, None] * eye[None] - self.A[None]
            rhs = np.broadcast_to(self.B, (points.size, *self.B.shape))
            try:
                X = np.linalg.solve(M, rhs)
            except np.linalg.LinAlgError:  # a point on a pole: that point gets inf, the others their value
                X = np.empty(rhs.shape, dtype=complex)
                for i in range(points.size):
                    try:
                        X[i] = np.linalg.solve(M[i], rhs[i])
                    except np.linalg.LinAlgError:
                        X[i] = np.inf
            out += self.C[None] @ X
        return out

    def at_frequencies(self, omega: np.ndarray) -> np.ndarray:
        """Frequency response at real ω [rad/s]: s = jω, or z = e^{jω ts}."""
        return self.freqresp(self.domain.boundary_points(omega))


def series(first: SS, second: SS) -> SS:
    """second ∘ first: u → first → second → y."""
    _same_domain(first, second)
    n1, n2 = first.n, second.n
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    D = second.D @ first.D
    return SS(A, B, C, D, first.ts)


def stack_outputs(*systems: SS) -> SS:
    """Systems sharing the same inputs, outputs stacked: y = [G1; G2; ...] u (block-diagonal state)."""
    for s in systems[1:]:
        _same_domain(systems[0], s)
    from scipy.linalg import block_diag

    A = block_diag(*[s.A for s in systems]) if any(s.n for s in systems) else np.zeros((0, 0))
    B = np.vstack([s.B for s in systems])
    C = block_diag(*[s.C for s in systems])
    D = np.vstack([s.D for s in systems])
    return SS(A, B, C, D, systems[0].ts)


def _same_domain(a: SS, b: SS) -> None:
    if (a.ts is None) != (b.ts is None) or (a.ts is not None and not np.isclose(a.ts, b.ts)):
        raise ValueError(f"time domains differ: ts={a.ts} vs ts={b.ts}")  # programming error (caller)
