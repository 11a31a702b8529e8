"""A seeded aircraft-size test plant in three realisations of the same transfer matrices.

The plant is a random airframe in series with a bank of first-order actuators, in the manner of flight
control case studies (redundant control surfaces in pairs, wind disturbances, a few sensors):

* airframe: ``n_air`` states, one of them a bias integrator (ẋ = 0, measured, driven by nothing: an
  uncontrollable mode at s = 0), the others random (one unstable real mode);
* ``pairs`` pairs of actuators a' = w (u − a); both actuators of a pair have the same bandwidth and move
  the same airframe input, so the difference of each pair is an unobservable mode;
* ``kd`` wind disturbances into the airframe; ``m`` outputs y = C x_air;
* actuator faults on ``faults`` of the actuators (additive on the commands, E_f = B columns);

Realisations (:func:`aircraft_plant`): ``"series"`` (n = n_air + 2·pairs, not minimal), ``"similar"`` (the
series form in random coordinates x = T x̃) and ``"minimal"`` (the minimal realisation of [u, d] → y,
n = n_air − 1 + pairs). All three have the same transfer matrices G_yu, G_yd, G_yf.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant


def _series(seed: int, n_air: int, pairs: int, kd: int, m: int, nf: int):
    rng = np.random.default_rng(seed)
    na = n_air - 1
    A1 = rng.standard_normal((na, na)) / np.sqrt(na) - 1.2 * np.eye(na)
    ev, V = np.linalg.eig(A1)
    A1 = A1 + (0.4 - ev.real.max()) * np.eye(na)  # exactly one (real or pair) unstable mode at +0.4
    A_air = np.zeros((n_air, n_air))
    A_air[1:, 1:] = A1  # state 0: the bias integrator, no dynamics, driven by nothing
    B_eff = np.vstack([np.zeros((1, pairs)), rng.standard_normal((na, pairs))])
    E_w = np.vstack([np.zeros((1, kd)), rng.standard_normal((na, kd))])
    C_air = rng.standard_normal((m, n_air))
    w = np.repeat(rng.uniform(10.0, 40.0, pairs), 2)  # bandwidths [rad/s], equal within a pair
    nu = 2 * pairs
    M = np.kron(np.eye(pairs), np.ones((1, 2))) / 2  # each airframe input: mean of its pair
    A = np.block([[A_air, B_eff @ M], [np.zeros((nu, n_air)), -np.diag(w)]])
    B = np.vstack([np.zeros((n_air, nu)), np.diag(w)])
    Ed = np.vstack([E_w, np.zeros((nu, kd))])
    C = np.hstack([C_air, np.zeros((m, nu))])
    faulty = np.sort(rng.choice(nu, size=nf, replace=False))
    return A, B, C, Ed, faulty


def _reachable_basis(A, B, rtol=1e-9):
    """Orthonormal basis of the reachable subspace of (A, B) by block Arnoldi with re-orthogonalisation
    (no powers of A)."""
    from scipy.linalg import orth

    scale = max(np.linalg.norm(A, 2), 1.0)
    V = orth(B, rcond=rtol)
    new = V
    while new.size and V.shape[1] < A.shape[0]:
        W = A @ new / scale
        for _ in range(2):
            W = W - V @ (V.T @ W)
        new = orth(W, rcond=rtol) if np.linalg.norm(W) > rtol else np.zeros((A.shape[0], 0))
        V = np.hstack([V, new])
    return V


def _minimal(A, B, C, Ed):
    """Minimal realisation of [u, d] → y: the reachable part, then its observable part."""
    BB = np.hstack([B, Ed])
    Vc = _reachable_basis(A, BB)
    Ac, Bc, Cc = Vc.T @ A @ Vc, Vc.T @ BB, C @ Vc
    Vo = _reachable_basis(Ac.T, Cc.T)
    Am, Bm, Cm = Vo.T @ Ac @ Vo, Vo.T @ Bc, Cc @ Vo
    return Am, Bm[:, :B.shape[1]], Cm, Bm[:, B.shape[1]:]


def aircraft_plant(realisation: str = "series", seed: int = 0, n_air: int = 10, pairs: int = 8, kd: int = 3,
                   m: int = 6, faults: int = 8) -> Plant:
    """The test plant in ``realisation`` ∈ {series, similar, minimal}."""
    A, B, C, Ed, faulty = _series(seed, n_air, pairs, kd, m, faults)
    if realisation == "similar":
        rng = np.random.default_rng(seed + 1000)
        T = rng.standard_normal(A.shape) + 3 * np.eye(A.shape[0])
        Ti = np.linalg.inv(T)
        A, B, C, Ed = Ti @ A @ T, Ti @ B, C @ T, Ti @ Ed
    elif realisation == "minimal":
        A, B, C, Ed = _minimal(A, B, C, Ed)
    elif realisation != "series":
        raise ValueError(realisation)
    n, ku, mm = A.shape[0], B.shape[1], C.shape[0]
    inputs = tuple(f"u{i + 1}" for i in range(ku))
    fl = [Fault(f"f_{inputs[i]}", "actuator", k, target=inputs[i]) for k, i in enumerate(faulty)]
    plant = Plant(A=A, B=B, C=C, D=np.zeros((mm, ku)), Ed=Ed, Fd=np.zeros((mm, kd)), Ef=B[:, faulty],
                  Ff=np.zeros((mm, len(faulty))), domain="continuous", ts=0.01,
                  states=tuple(f"x{i + 1}" for i in range(n)), inputs=inputs,
                  outputs=tuple(f"y{i + 1}" for i in range(mm)),
                  disturbances=tuple(DisturbanceGroup(f"wind{i + 1}", (i,), "l2", 1.0) for i in range(kd)),
                  faults=tuple(fl))
    return plant
