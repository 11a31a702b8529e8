"""Fault channels in Rosenbrock coordinates, and their evaluation on a scaled plant.

Every structural test of Ding 2008, Ch. 4 and Ch. 6 reduces to ranks of the Rosenbrock matrix

    P(p) = [A − pI, E; C, F]        (rank P(p) = n + rank G(p) where p is not a pole)

with different column sets (Thm 6.2). A fault ξ enters the Rosenbrock equations
P(p)[x; d] + Φ_ξ(p) ξ = [0; y − G_u u] through

* additive f_i:               Φ = [E_f,i; F_f,i]                           (n+m) × 1
* multiplicative θ (dA..dD):  Φ(p) = Ψ [X(p); I],  Ψ = [dA dB; dC dD],  X(p) = (pI − A)⁻¹B
  (first-order effect, Ding 2008 eqs. 4.6–4.10: the fault signal is θ·u; G_θ = [C(pI−A)⁻¹, I] Φ(p)).

For *decoupling* a multiplicative fault exactly (for any magnitude of θ) the additive rewrite of
Sec. 3.5 is used: f_M = θ [x; u] enters through the columns of Ψ, compressed to its
range (``decouple``). For additive faults both coincide.

All matrices are kept in scaled coordinates: T (diagonal balancing), α (time scale, p = α p̂) and S
(output row scaling): Â = T⁻¹AT/α, Ê = T⁻¹E/α, Ĉ = SCT, F̂ = SF, Ψ̂ = diag(T⁻¹/α, S) Ψ diag(T, I).
The scaled Rosenbrock matrix is diag(αT, S⁻¹)⁻¹ P(p) diag(T, I), so ranks and left null spaces are
those of the original (left null vectors map back by w = ŵ diag(αT, S⁻¹)⁻¹).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.linalg import left_null_space, orth, rank_info


@dataclass(frozen=True)
class FaultChannel:
    """One scalar fault ξ (Ding 2008, Sec. 4.1: faults are scalar) in scaled Rosenbrock coordinates."""

    name: str
    kind: str  # "additive" | "multiplicative"
    subkind: str  # actuator/sensor/process for additive; "theta_A", "theta_B+theta_C", ... otherwise
    decouple: np.ndarray  # (n+m) × r: columns to annihilate for exact decoupling (rewrite, Sec. 3.5)
    psi: np.ndarray  # (n+m) × (n+ku) for multiplicative (Φ(p) = Ψ [X(p); I]); (n+m) × 1 additive
    uses_state: bool  # Φ depends on X(p) (dA or dC present)


class ScaledPlant:
    """A :class:`~fdi_cli.model.plant.Plant` scaled once for all rank tests."""

    def __init__(self, plant, rtol: float = 1e-9):
        A = np.atleast_2d(np.asarray(plant.A, dtype=float))
        n = plant.n
        m = plant.m
        ku = plant.ku
        self.plant = plant
        self.n, self.m, self.ku = n, m, ku
        self.rtol = float(rtol)
        self.discrete = bool(plant.discrete)
        B = np.asarray(plant.B, dtype=float).reshape(n, ku)
        C = np.asarray(plant.C, dtype=float).reshape(m, n)
        D = np.asarray(plant.D, dtype=float).reshape(m, ku)
        Ed = np.asarray(plant.Ed, dtype=float).reshape(n, -1)
        Fd = np.asarray(plant.Fd, dtype=float).reshape(m, Ed.shape[1])
        Ef = np.asarray(plant.Ef, dtype=float).reshape(n, -1)
        Ff = np.asarray(plant.Ff, dtype=float).reshape(m, Ef.shape[1])
        for nm, M in (("A", A), ("B", B), ("C", C), ("D", D), ("Ed", Ed), ("Fd", Fd), ("Ef", Ef), ("Ff", Ff)):
            if not np.all(np.isfinite(M)):
                raise NumericsError(f"plant matrix {nm} has non-finite entries")
        # --- system balancing (TB01ID on [A, (B E_d E_f); C, 0]) and time scaling
        from fdi_cli.numerics.balancing import system_balance

        Ab, _, _, t = system_balance(A, np.hstack([B, Ed, Ef]), C)
        rho = float(np.max(np.abs(np.linalg.eigvals(Ab)))) if n else 0.0
        if not np.isfinite(rho) or rho <= 0:
            rho = float(np.linalg.norm(Ab, 2)) if n else 0.0
        alpha = rho if rho > 0 else 1.0
        # --- output scaling: rows of C T to unit norm (rows of [D F_d F_f] where C T has a zero row)
        nr = np.linalg.norm(C * t[None, :], axis=1) if n else np.zeros(m)
        rest = np.hstack([D, Fd, Ff])
        nd = np.linalg.norm(rest, axis=1) if rest.size else np.zeros(m)
        nr = np.where(nr > 0, nr, nd)
        out = np.where(nr > 0, 1.0 / np.where(nr > 0, nr, 1.0), 1.0)
        self.t, self.alpha, self.out = t, alpha, out
        self.A = Ab / alpha
        self.B = B / t[:, None] / alpha
        self.C = C * t[None, :] * out[:, None]
        self.D = D * out[:, None]
        self.Ed = Ed / t[:, None] / alpha
        self.Fd = Fd * out[:, None]
        self.eigs = np.linalg.eigvals(A) if n else np.zeros(0, complex)
        self.channels = tuple(self._channel(f, Ef, Ff) for f in plant.faults)

    # -- scaling of (n+m)-row objects
    def _rows(self, E, F) -> np.ndarray:
        return np.vstack([E / self.t[:, None] / self.alpha, F * self.out[:, None]])

    def _channel(self, f, Ef, Ff) -> FaultChannel:
        n, m, ku = self.n, self.m, self.ku
        if f.additive:
            col = f.column
            if col is None or not (0 <= col < Ef.shape[1]):
                raise NumericsError(f"fault '{f.name}': column {col} outside E_f/F_f (k_f = {Ef.shape[1]})")
            phi = self._rows(Ef[:, [col]], Ff[:, [col]])
            return FaultChannel(f.name, "additive", f.kind, phi, phi, False)
        dA = np.zeros((n, n)) if f.dA is None else np.asarray(f.dA, dtype=float).reshape(n, n)
        dB = np.zeros((n, ku)) if f.dB is None else np.asarray(f.dB, dtype=float).reshape(n, ku)
        dC = np.zeros((m, n)) if f.dC is None else np.asarray(f.dC, dtype=float).reshape(m, n)
        dD = np.zeros((m, ku)) if f.dD is None else np.asarray(f.dD, dtype=float).reshape(m, ku)
        parts = [nm for nm, M in (("theta_A", f.dA), ("theta_B", f.dB), ("theta_C", f.dC), ("theta_D", f.dD))
                 if M is not None and np.any(M)]
        t, a, o = self.t, self.alpha, self.out
        # Ψ̂ = diag(T⁻¹/α, S) [dA dB; dC dD] diag(T, I)
        psi = np.vstack([
            np.hstack([dA * t[None, :] / t[:, None] / a, dB / t[:, None] / a]),
            np.hstack([dC * t[None, :] * o[:, None], dD * o[:, None]]),
        ])
        dec = orth(psi, self.rtol) if psi.size else np.zeros((n + m, 0))
        return FaultChannel(f.name, "multiplicative", "+".join(parts) or "none", dec, psi,
                            bool(np.any(dA) or np.any(dC)))

    # -- evaluation --------------------------------------------------------------------------
    def X(self, p: complex) -> np.ndarray | None:
        """X̂(p̂) = (p̂I − Â)⁻¹B̂ (None if p̂ is numerically a pole)."""
        n = self.n
        if n == 0:
            return np.zeros((0, self.ku), complex)
        M = p * np.eye(n) - self.A
        if np.linalg.cond(M) > 1e12:
            return None
        return np.linalg.solve(M, self.B.astype(complex))

    def phi(self, ch: FaultChannel, p: complex, X=None) -> np.ndarray | None:
        """Φ̂_ξ(p̂), (n+m) × width; None if it needs X̂ at a pole."""
        if ch.kind == "additive":
            return ch.psi.astype(complex)
        if X is None:
            X = self.X(p)
        if X is None:
            if ch.uses_state:
                return None
            X = np.zeros((self.n, self.ku), complex)
        return ch.psi @ np.vstack([X, np.eye(self.ku)])

    def rosenbrock_d(self, p: complex) -> np.ndarray:
        """[Â − p̂I, Ê_d; Ĉ, F̂_d]."""
        n = self.n
        top = np.hstack([self.A - p * np.eye(n), self.Ed]) if n else np.zeros((0, self.Ed.shape[1]))
        bot = np.hstack([self.C, self.Fd])
        return np.vstack([top, bot]).astype(complex)

    def output_map(self, p: complex) -> np.ndarray | None:
        """[Ĉ(p̂I − Â)⁻¹, I_m]: G_ξ(p̂) = output_map · Φ̂_ξ(p̂) (None at a pole)."""
        n = self.n
        if n == 0:
            return np.eye(self.m, dtype=complex)
        M = p * np.eye(n) - self.A
        if np.linalg.cond(M) > 1e12:
            return None
        return np.hstack([np.linalg.solve(M.T, self.C.T.astype(complex)).T, np.eye(self.m)])

    def to_scaled_point(self, p: complex) -> complex:
        return p / self.alpha

    def fault_channel(self, name: str) -> FaultChannel:
        for ch in self.channels:
            if ch.name == name:
                return ch
        raise KeyError(name)


def colnorm(M: np.ndarray) -> np.ndarray:
    """Columns scaled to unit norm; zero columns dropped (rank and left null space unchanged)."""
    if M.size == 0:
        return M
    nc = np.linalg.norm(M, axis=0)
    keep = nc > 0
    return M[:, keep] / nc[keep]


def limit_left_null(P0: np.ndarray, J: np.ndarray, target: int, rtol: float, smax: int) -> tuple[np.ndarray, int]:
    """Row space {w(p0)} of the polynomial left annihilators w(p) of the pencil P(p) = P0 − (p − p0) J.

    Used at a point p0 where the pencil loses rank (an invariant or decoupling zero at p0): the left
    null space of P(p0) is then larger than the limit of the generic one, and only w(p0) for
    polynomial annihilators w(p) = Σ w_i (p − p0)^i are realisable as residual generators. The chain
    w_0 P0 = 0, w_i P0 = w_{i−1} J (i = 1..s), w_s J = 0 is solved for s = 0, 1, ... until the
    projected space has the generic dimension ``target`` (a minimal polynomial basis is irreducible,
    so its value at p0 has full row rank). Returns (orthonormal rows, degree s used).
    """
    r, c = P0.shape
    if target <= 0:
        return np.zeros((0, r), complex), 0
    basis = np.zeros((0, r), complex)
    for s in range(0, smax + 1):
        big = np.zeros(((s + 1) * r, (s + 2) * c), complex)
        for i in range(s + 1):
            big[i * r:(i + 1) * r, i * c:(i + 1) * c] = P0
            big[i * r:(i + 1) * r, (i + 1) * c:(i + 2) * c] = -J if i < s else J
        W = left_null_space(colnorm(big), rtol)
        if W.shape[0] == 0:
            continue
        Q = orth(W[:, :r].T, rtol)  # columns span (row space of w_0)ᵀ; Qᵀ has orthonormal rows
        basis = Q.T
        if basis.shape[0] >= target:
            return basis, s
    raise NumericsError(f"limit null space at a zero of the pencil: dimension {basis.shape[0]} < {target} after degree {smax}")


def rank_of(M: np.ndarray, rtol: float):
    return rank_info(colnorm(M), rtol)
