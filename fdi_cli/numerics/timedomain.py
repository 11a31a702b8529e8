"""The time domain of a system — continuous (s, the jω axis) or discrete with sampling time ts (z, the unit
circle) — as one object that owns the decisions that differ between the two: stability, the stability
boundary, its frequency points, the Lyapunov equation, the time axis (samples or seconds) and the ZOH
discretisation (Ding 2008, Sec. 3.1: the continuous and the sampled model; Sec. 2.1: the norms they define).
Code that holds a :class:`TimeDomain` calls these methods instead of branching on ``discrete``.

The stability predicate itself is :func:`fdi_cli.numerics.stability.is_stable` and the filter Riccati equation
:func:`fdi_cli.numerics.factorization.filter_riccati` (each with its own per-domain formula); this class
delegates to the former and does not solve Riccati equations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fdi_cli.numerics import stability


@dataclass(frozen=True)
class TimeDomain:
    """Continuous time (``ts`` None) or discrete time with sampling time ``ts`` [s]."""

    ts: float | None = None

    @classmethod
    def of(cls, discrete: bool, ts: float | None = None) -> TimeDomain:
        """The domain of a system given as (discrete, ts).

        Parameters
        ----------
        discrete : bool
            Discrete time.
        ts : float or None
            Its sampling time (ignored for continuous time). None in discrete time: one sample is the time
            unit (ts = 1), for the decisions that do not depend on ts (stability, Lyapunov equation).

        Returns
        -------
        TimeDomain

        Examples
        --------
        >>> TimeDomain.of(True, 0.1).ts, TimeDomain.of(False, 0.1).ts, TimeDomain.of(True).ts
        (0.1, None, 1.0)
        """
        if not discrete:
            return cls(None)
        return cls(1.0 if ts is None else float(ts))

    @property
    def discrete(self) -> bool:
        return self.ts is not None

    @property
    def name(self) -> str:
        """``"discrete"`` or ``"continuous"`` (the values of the spec's ``plant.domain``)."""
        return "discrete" if self.discrete else "continuous"

    @property
    def boundary_name(self) -> str:
        """The stability boundary in words: "the unit circle" or "the jω axis" (for messages)."""
        return "the unit circle" if self.discrete else "the jω axis"

    @property
    def unstable_region(self) -> str:
        """Where the unstable poles lie, in words: "on or outside the unit circle" or "with Re >= 0"."""
        return "on or outside the unit circle" if self.discrete else "with Re >= 0"

    @property
    def boundary_at_infinity(self) -> bool:
        """The stability boundary reaches p = ∞, where G(∞) = D: True for the jω axis (ω → ∞), False for
        the unit circle, whose frequencies end at π/ts (Ding 2008, (7.292): rank conditions "incl. ∞ in CT";
        Sec. 7.2: the H− index over the whole axis includes σ_min(D) at ω = ∞)."""
        return not self.discrete

    @property
    def time_unit(self) -> float:
        """The unit in which the domain counts time, in seconds: one sample ts (discrete), 1 s (continuous).
        A duration given in the domain's unit (spec ``simulation.duration``) times this is in seconds."""
        return self.ts if self.discrete else 1.0

    def sample_duration(self, ts: float) -> float:
        """The length of one sample of a signal sampled at ``ts``, in the domain's time unit: 1 (discrete:
        sums over samples, the ℓ2 norm of Ding 2008, Sec. 2.1) or ts seconds (continuous: the Riemann sum of
        the L2 integral). Windows of n samples measure n times this.

        Parameters
        ----------
        ts : float
            Sampling time of the signal [s] (unused in discrete time).

        Returns
        -------
        float
            1 (an int, so that sample counts stay exact) or ``ts``.
        """
        return 1 if self.discrete else ts

    @property
    def nyquist(self) -> float:
        """The highest frequency of the boundary [rad/s]: π/ts, or ∞ in continuous time."""
        return math.pi / self.ts if self.discrete else math.inf

    def is_stable(self, poles, tol: float | None = None, zeros: bool = False):
        """:func:`fdi_cli.numerics.stability.is_stable` in this domain."""
        return stability.is_stable(poles, self.discrete, tol, zeros=zeros)

    def on_boundary(self, z, scale: float = 1.0, tol: float | None = None) -> np.ndarray:
        """:func:`fdi_cli.numerics.stability.on_boundary` in this domain."""
        return stability.on_boundary(z, self.discrete, scale, tol)

    def boundary_points(self, omega) -> np.ndarray:
        """The points of the stability boundary at the frequencies ω [rad/s]: s = jω, or z = e^{jω ts}."""
        omega = np.asarray(omega, dtype=float)
        return np.exp(1j * omega * self.ts) if self.discrete else 1j * omega

    def sampling_to(self, target: TimeDomain) -> float | None:
        """The sampling time at which a system of this domain is brought into ``target``: target.ts for a
        continuous system and a discrete target (ZOH, :meth:`c2d`), None when both are of the same kind.

        Parameters
        ----------
        target : TimeDomain
            The domain wanted (e.g. a generator's, for the plant it is composed with).

        Returns
        -------
        float or None

        Raises
        ------
        ValueError
            A discrete system cannot be brought into continuous time (a programming error: designs for a
            discrete plant are discrete).
        """
        if self.discrete and not target.discrete:
            raise ValueError("a continuous-time generator cannot be composed with a discrete plant")  # programming error (caller)
        return target.ts if target.discrete and not self.discrete else None

    def continuous_poles(self, poles) -> np.ndarray:
        """The poles as continuous-time rates [1/s]: themselves, or s = ln(z)/ts (poles at z = 0 dropped)."""
        p = np.asarray(poles)
        if not self.discrete:
            return p
        p = p[np.abs(p) > 0]
        return np.log(p.astype(complex)) / self.ts

    @property
    def dc(self) -> float:
        """The point of the stability boundary at ω = 0, where constant signals live.

        Returns
        -------
        float
            s = 0 in continuous time, z = 1 in discrete time (Ding 2008, Sec. 3.1).
        """
        return 1.0 if self.discrete else 0.0

    @property
    def dc_label(self) -> str:
        """:attr:`dc` as it is written in messages.

        Returns
        -------
        str
            ``"s = 0"`` or ``"z = 1"``.
        """
        return "z = 1" if self.discrete else "s = 0"

    def time_scale(self, alpha):
        """The factor by which the time axis of a design may be scaled (Ding 2008, Sec. 6.2.3, Example 6.3: the
        rank decisions of stiff plants need it): ``alpha`` in continuous time (s → s/α keeps the jω axis and
        maps stability to stability), 1 in discrete time (z has no such scaling: the unit circle would move).

        Parameters
        ----------
        alpha : float or None
            The scale a continuous-time design would use (None: the caller's default).

        Returns
        -------
        float or None
            ``alpha``, or 1.0 in discrete time.
        """
        return 1.0 if self.discrete else alpha

    def from_continuous_poles(self, rates) -> np.ndarray:
        """Continuous-time poles (rates s [1/s]) as poles of this domain: s itself, or e^{s ts}, the pole of the
        zero-order-hold equivalent of 1/(p − s) (Ding 2008, Sec. 3.1); the inverse of :meth:`continuous_poles`.

        Parameters
        ----------
        rates : array_like
            Continuous-time poles s.

        Returns
        -------
        ndarray
            Complex poles in this domain, same shape.
        """
        s = np.asarray(rates, complex)
        return np.exp(s * self.ts) if self.discrete else s

    def lyapunov(self, A: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The controllability-type Lyapunov equation A P + P Aᵀ + Q = 0, or A P Aᵀ − P + Q = 0 (Ding 2008, (7.4)).

        Parameters
        ----------
        A : ndarray
            n × n, stable in this domain.
        Q : ndarray
            n × n, symmetric.

        Returns
        -------
        tuple
            (P, ‖residual‖₂, the size of the equation's terms against which the residual is judged).
        """
        from scipy.linalg import solve_continuous_lyapunov, solve_discrete_lyapunov

        if self.discrete:
            P = solve_discrete_lyapunov(A, Q)
            res = A @ P @ A.T - P + Q
            scale = np.linalg.norm(A, 2) ** 2 * np.linalg.norm(P, 2) + np.linalg.norm(P, 2) + np.linalg.norm(Q, 2)
        else:
            P = solve_continuous_lyapunov(A, -Q)
            res = A @ P + P @ A.T + Q
            scale = 2 * np.linalg.norm(A, 2) * np.linalg.norm(P, 2) + np.linalg.norm(Q, 2)
        return P, float(np.linalg.norm(res, 2)), float(scale)

    def least_stable(self, poles) -> complex:
        """The pole nearest to (or farthest beyond) the stability boundary: largest Re s, or largest |z|.

        Parameters
        ----------
        poles : array_like
            Complex poles, shape (n,), n ≥ 1.

        Returns
        -------
        complex
            The pole that decides stability, for messages.
        """
        p = np.asarray(poles)
        return p[np.argmax(np.abs(p) if self.discrete else p.real)]

    def lyapunov_operator(self, A, P):
        """Aᵀ P + P A, or Aᵀ P A − P: the derivative (difference) of V = xᵀ P x along x' = A x, which is ≺ 0 for
        a Lyapunov matrix P ≻ 0 (Ding 2008, Sec. 7.2). ``P`` may be a cvxpy expression.

        Parameters
        ----------
        A : ndarray
            n × n.
        P : ndarray or cvxpy expression
            n × n, symmetric.

        Returns
        -------
        ndarray or cvxpy expression
            n × n.
        """
        return A.T @ P @ A - P if self.discrete else A.T @ P + P @ A

    def bounded_real_blocks(self, P, PA, PB, C, D, g, h) -> list[list]:
        """Block rows of the bounded real lemma matrix that must be ≺ 0 for ‖(A, B, C, D)‖∞ < γ (Ding 2008,
        Lemma 7.8 CT, Lemma 7.9 DT), from the products P A, P B (so that structured P and the change of
        variables Y = P L can be used):
        CT ``[[He(PA), PB, Cᵀ], [·, −gI, Dᵀ], [·, ·, −hI]]``,
        DT ``[[−P, PA, PB, 0], [·, −P, 0, Cᵀ], [·, ·, −gI, Dᵀ], [·, ·, ·, −hI]]``.

        Parameters
        ----------
        P, PA, PB : ndarray or cvxpy expression
            n × n, n × n, n × k_w.
        C, D : ndarray
            k_r × n, k_r × k_w.
        g, h : float or cvxpy expression
            The weights of the input and output blocks: (γ², 1) or (γ, γ).

        Returns
        -------
        list of list
            The block rows (for ``np.block`` / ``cvxpy.bmat``).
        """
        n, nw, nr = PA.shape[0], PB.shape[1], C.shape[0]
        if not self.discrete:
            return [[PA + PA.T, PB, C.T],
                    [PB.T, -g * np.eye(nw), D.T],
                    [C, D, -h * np.eye(nr)]]
        return [[-P, PA, PB, np.zeros((n, nr))],
                [PA.T, -P, np.zeros((n, nw)), C.T],
                [PB.T, np.zeros((nw, n)), -g * np.eye(nw), D.T],
                [np.zeros((nr, n)), C, D, -h * np.eye(nr)]]

    def extended_bounded_real_blocks(self, P, G, GA, GB, C, D, g, eps=None) -> list[list]:
        """Block rows of the extended (dilated) bounded real lemma with a slack G decoupled from P, ≺ 0 for
        ‖·‖∞ < γ; affine in (P, A, B, C, D) for fixed G (and ε), so vertex matrices P_i with one G certify a polytope.
        DT (de Oliveira, Geromel & Bernussou 2002): ``[[P − G − Gᵀ, GA, GB, 0], [·, −P, 0, Cᵀ], [·, ·, −γI, Dᵀ],
        [·, ·, ·, −γI]]``; CT (Finsler's lemma with the multiplier [G; εG; 0], Pipeleers et al. 2009):
        ``[[He(GA), P − G + ε(GA)ᵀ, GB, Cᵀ], [·, −ε He(G), εGB, 0], [·, ·, −γI, Dᵀ], [·, ·, ·, −γI]]``.

        Parameters
        ----------
        P, G, GA, GB : ndarray or cvxpy expression
            n × n, n × n, n × n, n × k_w.
        C, D : ndarray
            k_r × n, k_r × k_w.
        g : float or cvxpy expression
            γ.
        eps : float or cvxpy parameter, optional
            ε > 0 of the CT form (unused in discrete time).

        Returns
        -------
        list of list
            The block rows.
        """
        n, nw, nr = GA.shape[0], GB.shape[1], C.shape[0]
        if self.discrete:
            return [[P - G - G.T, GA, GB, np.zeros((n, nr))],
                    [GA.T, -P, np.zeros((n, nw)), C.T],
                    [GB.T, np.zeros((nw, n)), -g * np.eye(nw), D.T],
                    [np.zeros((nr, n)), C, D, -g * np.eye(nr)]]
        X12 = P - G + eps * GA.T
        return [[GA + GA.T, X12, GB, C.T],
                [X12.T, -eps * (G + G.T), eps * GB, np.zeros((n, nr))],
                [GB.T, eps * GB.T, -g * np.eye(nw), D.T],
                [C, np.zeros((nr, n)), D, -g * np.eye(nr)]]

    def h2_output_gramian(self, C: np.ndarray, P: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Σ_k h(k) h(k)ᵀ of the impulse response h of (A, B, C, D): C P Cᵀ + D Dᵀ in discrete time
        (h(0) = D), C P Cᵀ in continuous time (where D must be 0 for a finite H2 norm), P the controllability
        gramian of :meth:`lyapunov` (Ding 2008, Sec. 2.1, (7.4)): ‖G‖₂² is its trace, the generalised H2
        norm the root of its largest eigenvalue.

        Parameters
        ----------
        C : ndarray
            m × n.
        P : ndarray
            n × n, A P Aᵀ − P + B Bᵀ = 0 or A P + P Aᵀ + B Bᵀ = 0.
        D : ndarray
            m × k.

        Returns
        -------
        ndarray
            m × m, symmetric positive semidefinite.
        """
        M = C @ P @ C.T
        return M + D @ D.T if self.discrete else M

    def c2d(self, A: np.ndarray, B: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) sampled with zero-order hold at ``ts``: e^{A ts} and ∫₀^ts e^{Aτ} dτ B from continuous time;
        a discrete system is returned as it is.

        Parameters
        ----------
        A : ndarray
            n × n.
        B : ndarray
            n × k.
        ts : float
            Sampling time [s].

        Returns
        -------
        tuple of ndarray
            (A_d, B_d).
        """
        if self.discrete:
            return A, B
        from scipy.linalg import expm

        n, k = A.shape[0], B.shape[1]
        M = np.zeros((n + k, n + k))
        M[:n, :n], M[:n, n:] = A, B
        E = expm(M * ts)
        return E[:n, :n], E[:n, n:]


__all__ = ["TimeDomain"]
