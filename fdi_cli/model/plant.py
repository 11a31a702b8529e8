"""The plant: nominal state space with named channel groups (Ding 2008, Sec. 3.1–3.5).

    x' = A x + B u + E_d d + E_f f + B_w w          (x(k+1) = ... if discrete)
    y  = C x + D u + F_d d + F_f f + v

u known inputs, d deterministic unknown inputs (grouped, each group with an optional L2 or peak
bound), f additive faults, w process noise (covariance Q_w), v measurement noise (covariance R_v).
Multiplicative faults are kept separately as (dA, dB, dC, dD): the faulty plant is A + θ dA, ...
(Ding 2008, eq. 3.36–3.40).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from fdi_cli.errors import MethodNotApplicable, SpecError
from fdi_cli.numerics.timedomain import TimeDomain


@dataclass(frozen=True)
class DisturbanceGroup:
    """One declared unknown input: columns ``cols`` of E_d/F_d and its bound."""

    name: str
    cols: tuple[int, ...]
    bound_kind: str | None = None  # "l2" | "peak" | None
    bound: float | None = None
    signal: str = "random"

    @property
    def channels(self) -> tuple[str, ...]:
        if len(self.cols) == 1:
            return (self.name,)
        return tuple(f"{self.name}[{i}]" for i in range(len(self.cols)))


@dataclass(frozen=True)
class Fault:
    """A declared fault. Additive faults index a column of E_f/F_f; multiplicative carry dA..dD."""

    name: str
    kind: str  # actuator | sensor | process | multiplicative
    column: int | None = None  # additive: column of E_f, F_f
    dA: np.ndarray | None = None
    dB: np.ndarray | None = None
    dC: np.ndarray | None = None
    dD: np.ndarray | None = None
    target: str | None = None  # input/output name for actuator/sensor faults
    range: tuple[float, float] | None = None

    @property
    def additive(self) -> bool:
        return self.kind != "multiplicative"


@dataclass(frozen=True)
class Plant:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ed: np.ndarray
    Fd: np.ndarray
    Ef: np.ndarray
    Ff: np.ndarray
    domain: str = "continuous"  # "continuous" | "discrete"
    ts: float | None = None
    states: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    disturbances: tuple[DisturbanceGroup, ...] = ()
    faults: tuple[Fault, ...] = ()  # spec order, additive and multiplicative
    Bw: np.ndarray | None = None  # process noise input (n x q)
    Qw: np.ndarray | None = None  # its covariance (q x q)
    Rv: np.ndarray | None = None  # measurement noise covariance (m x m)
    x0: np.ndarray | None = None
    meta: dict = field(default_factory=dict, compare=False)

    # ---- sizes -------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.C.shape[0]

    @property
    def ku(self) -> int:
        return self.B.shape[1]

    @property
    def kd(self) -> int:
        return self.Ed.shape[1]

    @property
    def kf(self) -> int:
        return self.Ef.shape[1]

    @property
    def discrete(self) -> bool:
        return self.domain == "discrete"

    @property
    def time_domain(self) -> TimeDomain:
        """The plant's :class:`~fdi_cli.numerics.timedomain.TimeDomain` (``ts`` None for a continuous plant,
        whatever sampling time it declares for simulation)."""
        return TimeDomain.of(self.discrete, self.ts)

    @property
    def fault_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.faults)

    @property
    def additive_faults(self) -> tuple[Fault, ...]:
        return tuple(f for f in self.faults if f.additive)

    @property
    def multiplicative_faults(self) -> tuple[Fault, ...]:
        return tuple(f for f in self.faults if not f.additive)

    @property
    def disturbance_channels(self) -> tuple[str, ...]:
        return tuple(c for g in self.disturbances for c in g.channels)

    def fault(self, name: str) -> Fault:
        for f in self.faults:
            if f.name == name:
                return f
        raise KeyError(name)

    def fault_columns(self, fault: Fault) -> tuple[np.ndarray, np.ndarray]:
        """(E, F) columns through which ``fault`` enters, n×1 and m×1. Additive faults only."""
        return self.Ef[:, [fault.column]], self.Ff[:, [fault.column]]

    def with_faults(self, thetas: dict[str, float]) -> Plant:
        """The plant with multiplicative faults set to constant values θ (Ding 2008, eq. 3.36)."""
        A, B, C, D = self.A.copy(), self.B.copy(), self.C.copy(), self.D.copy()
        for name, theta in thetas.items():
            f = self.fault(name)
            for M, dM in ((A, f.dA), (B, f.dB), (C, f.dC), (D, f.dD)):
                if dM is not None:
                    M += theta * dM
        return replace(self, A=A, B=B, C=C, D=D)

    # ---- discretisation ----------------------------------------------------------------------
    def c2d(self, ts: float) -> Plant:
        """Zero-order-hold discretisation of every channel group (u, d, f, w) with step ``ts``.

        Multiplicative fault matrices are mapped to first order in θ: dA_d = ∂/∂θ expm((A+θ dA) ts)
        and dB_d likewise, computed exactly by one block exponential (Van Loan). Noise w is taken as
        a sampled sequence held over each interval, so its input matrix is discretised like u.
        """
        if self.discrete:
            if self.ts is not None and not np.isclose(self.ts, ts):
                raise SpecError("plant.ts", f"the plant is discrete with ts = {self.ts}; it cannot be resampled to {ts}")
            return self
        n = self.n
        Bw = self.Bw if self.Bw is not None else np.zeros((n, 0))
        blocks = [self.B, self.Ed, self.Ef, Bw]
        Ball = np.hstack(blocks)
        Ad, Bd_all = zoh(self.A, Ball, ts)
        sizes = np.cumsum([0] + [b.shape[1] for b in blocks])
        Bu, Ed, Ef, Bwd = (Bd_all[:, sizes[i]:sizes[i + 1]] for i in range(4))
        faults = tuple(self._c2d_fault(f, ts) if not f.additive else f for f in self.faults)
        return replace(self, A=Ad, B=Bu, Ed=Ed, Ef=Ef, Bw=Bwd if self.Bw is not None else None,
                       domain="discrete", ts=float(ts), faults=faults)

    @property
    def can_be_sampled(self) -> bool:
        """Discrete, or continuous with a sampling time ``ts``: :meth:`sampled` applies."""
        return self.discrete or self.ts is not None

    def sampled(self, method: str, purpose: str = "to be discretised") -> Plant:
        """The plant in discrete time, for a method whose relation is discrete (parity space, Kalman filter):
        itself, or ZOH-sampled at its ``ts`` (:meth:`c2d`; Ding 2008, Sec. 3.1).

        Parameters
        ----------
        method : str
            The method that needs it, named in the refusal.
        purpose : str
            The end of the refusal "a continuous plant needs plant.ts ...".

        Returns
        -------
        Plant
            Discrete.

        Raises
        ------
        MethodNotApplicable
            A continuous plant without ``ts``.
        """
        if not self.can_be_sampled:
            raise MethodNotApplicable(method, f"a continuous plant needs plant.ts {purpose}")
        return self.c2d(self.ts)

    def in_domain(self, target: TimeDomain) -> Plant:
        """The plant in the domain ``target`` (e.g. a sampled generator's): ZOH-sampled at target.ts when it is
        continuous and ``target`` discrete, itself otherwise
        (:meth:`~fdi_cli.numerics.timedomain.TimeDomain.sampling_to`).

        Parameters
        ----------
        target : TimeDomain
            The domain wanted.

        Returns
        -------
        Plant

        Raises
        ------
        ValueError
            A discrete plant and a continuous target (programming error: designs for a discrete plant are
            discrete).
        """
        ts = self.time_domain.sampling_to(target)
        return self if ts is None else self.c2d(ts)

    def _c2d_fault(self, f: Fault, ts: float) -> Fault:
        from scipy.linalg import expm

        n, ku = self.n, self.ku
        dA = f.dA if f.dA is not None else np.zeros((n, n))
        dB = f.dB if f.dB is not None else np.zeros((n, ku))
        # d/dθ of [[A+θdA, B+θdB],[0,0]] exponential via the block-triangular trick
        M0 = np.zeros((n + ku, n + ku))
        M0[:n, :n], M0[:n, n:] = self.A, self.B
        M1 = np.zeros_like(M0)
        M1[:n, :n], M1[:n, n:] = dA, dB
        big = np.block([[M0, M1], [np.zeros_like(M0), M0]]) * ts
        E = expm(big)
        dE = E[: n + ku, n + ku:]
        dAd = dE[:n, :n] if f.dA is not None or f.dB is not None else None
        dBd = dE[:n, n:] if f.dA is not None or f.dB is not None else None
        return replace(f, dA=dAd, dB=dBd)


def plant_from_matrices(A, B=None, C=None, D=None, Ed=None, Fd=None, Ef=None, Ff=None, *,
                        domain: str = "continuous", ts: float | None = None, faults=None, extra_faults=(),
                        bound_kind: str | None = None, bound: float | None = None, names: bool = False) -> Plant:
    """A :class:`Plant` from bare matrices, for the Python API and tests (model of Ding 2008, Sec. 3.1–3.5).

    Omitted matrices are zero with the implied sizes (a flat B, E_d, E_f is reshaped to n rows).

    Parameters
    ----------
    A : array_like
        State matrix, n × n.
    B : array_like, optional
        Known-input matrix, n × k_u.
    C : array_like
        Output matrix, m × n (required).
    D : array_like, optional
        Known-input feedthrough, m × k_u.
    Ed : array_like, optional
        Unknown-input matrix, n × k_d.
    Fd : array_like, optional
        Unknown-input feedthrough, m × k_d.
    Ef : array_like, optional
        Fault input matrix, n × k_f.
    Ff : array_like, optional
        Fault feedthrough, m × k_f.
    domain : {"continuous", "discrete"}
        Time domain.
    ts : float, optional
        Sampling time (discrete plants; continuous plants use it to discretise).
    faults : sequence of Fault, optional
        The additive faults; default one process fault ``f1, f2, ...`` per E_f/F_f column.
    extra_faults : sequence of Fault
        Further (multiplicative) faults, appended.
    bound_kind : {"l2", "peak"}, optional
        Bound of every disturbance group ``d1, d2, ...`` (one per E_d column).
    bound : float, optional
        Its value.
    names : bool
        Name states, inputs and outputs x_i, u_i, y_i.

    Returns
    -------
    Plant
        The plant.

    Examples
    --------
    >>> from fdi_cli.model.plant import plant_from_matrices
    >>> p = plant_from_matrices([[-1.0]], B=[1.0], C=[[1.0]], Ef=[1.0])
    >>> p.n, p.m, p.ku, p.kf, p.fault_names
    (1, 1, 1, 1, ('f1',))
    """
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    B = np.zeros((n, 0)) if B is None else np.asarray(B, float).reshape(n, -1)
    C = np.asarray(C, float).reshape(-1, n)
    m, ku = C.shape[0], B.shape[1]
    D = np.zeros((m, ku)) if D is None else np.asarray(D, float).reshape(m, ku)
    Ed = np.zeros((n, 0)) if Ed is None else np.asarray(Ed, float).reshape(n, -1)
    Fd = np.zeros((m, Ed.shape[1])) if Fd is None else np.asarray(Fd, float).reshape(m, -1)
    Ef = np.zeros((n, 0)) if Ef is None else np.asarray(Ef, float).reshape(n, -1)
    Ff = np.zeros((m, Ef.shape[1])) if Ff is None else np.asarray(Ff, float).reshape(m, -1)
    if faults is None:
        faults = [Fault(f"f{i + 1}", "process", i) for i in range(Ef.shape[1])]
    groups = tuple(DisturbanceGroup(f"d{i + 1}", (i,), bound_kind, bound) for i in range(Ed.shape[1]))
    labels = {}
    if names:
        labels = {"states": tuple(f"x{i}" for i in range(n)), "inputs": tuple(f"u{i}" for i in range(ku)),
                  "outputs": tuple(f"y{i}" for i in range(m))}
    return Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff, domain=domain, ts=ts,
                 faults=tuple(faults) + tuple(extra_faults), disturbances=groups, **labels)


def zoh(A: np.ndarray, B: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (e^{A ts}, ∫₀^ts e^{A τ} dτ B), by one block exponential
    (Ding 2008, Sec. 3.1, sampled-data model).

    Parameters
    ----------
    A : ndarray
        State matrix, n × n.
    B : ndarray
        Input matrix, n × k.
    ts : float
        Sampling time [s].

    Returns
    -------
    tuple of ndarray
        (A_d, n × n; B_d, n × k).
    """
    return TimeDomain(None).c2d(A, B, ts)
