"""Shared plants and helpers of the observer and decoupling tests: the EHSA and LIP100 data of the book's examples,
design by name, and an independent composition of an exported generator with its plant."""

from __future__ import annotations

import numpy as np
from budget import scaled
from scipy.linalg import expm

from fdi_cli.design.registry import get_method
from fdi_cli.model.options import validate_options
from fdi_cli.model.plant import Fault, plant_from_matrices

#: random plants per check (tests marked slow): 50 at the full budget, 25 for ``make test`` (FDI_SLOW_BUDGET = 0.5)
N_PLANTS = scaled(50, minimum=25)

# ---- benchmark data (Ch. 5–6 digest §2.0, repaired C / E_d) -----------------------------------
EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_B = np.array([[3.3973e4], [0], [0], [0], [0]])
EHSA_C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
EHSA_Ed = np.array([[0], [-1 / 7], [0], [0], [0]])
EHSA_L = np.array([[-9.2418e-5, 3.0326e3], [1.6676e-3, 7.1992e4], [5.6e-7, -19.116], [3.2451e4, -1.02e12],
                   [-1.8795e-7, 1.262e3]])
LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_B = np.array([[0], [0], [-6.1343], [84.303]])
LIP_C = np.eye(4)[:3]


def make_plant(A, B, C, D=None, Ed=None, Fd=None, Ef=None, Ff=None, domain="continuous", ts=None, names=None):
    faults = None if names is None else [Fault(nm, "process", i) for i, nm in enumerate(names)]
    return plant_from_matrices(A, B, C, D, Ed, Fd, Ef, Ff, domain=domain, ts=ts, faults=faults)


def ehsa():
    return make_plant(EHSA_A, EHSA_B, EHSA_C, Ed=EHSA_Ed, Ef=np.hstack([EHSA_B, np.zeros((5, 2))]),
                      Ff=np.hstack([np.zeros((2, 1)), np.eye(2)]))


def lip100():
    return make_plant(LIP_A, LIP_B, LIP_C, Ed=LIP_B, Ef=np.hstack([LIP_B, np.zeros((4, 3))]),
                      Ff=np.hstack([np.zeros((3, 1)), np.eye(3)]), names=["f_A", "f_S1", "f_S2", "f_S3"])


def design(name, plant, **opts):
    m = get_method(name)
    return m.design(plant, validate_options(m.options, opts, "design", None))


# ---- independent composition (no fdi_cli numerics) -------------------------------------------

def tf_at(A, B, C, D, p):
    if A.shape[0] == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(p * np.eye(A.shape[0]) - A, B) + D


def zoh(A, B, ts):
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * ts)
    return E[:n, :n], E[:n, n:]


_ZOH_CACHE: dict = {}


def composed(plant, gen, p):
    """(R_u, R_d, R_f, scale_u) at p from the exported generator (A, B, C, D) and the plant."""
    A, C = plant.A, plant.C
    Ball = np.hstack([plant.B, plant.Ed, plant.Ef])
    if gen.ts is not None and plant.domain == "continuous":
        key = (id(plant), gen.ts)
        if key not in _ZOH_CACHE:
            _ZOH_CACHE.clear()
            _ZOH_CACHE[key] = (plant, zoh(plant.A, Ball, gen.ts))
        A, Ball = _ZOH_CACHE[key][1]
    ku, kd = plant.ku, plant.kd
    Dall = np.hstack([plant.D, plant.Fd, plant.Ff])
    G = tf_at(A, Ball, C, Dall, p)
    Rg = tf_at(gen.A, gen.B, gen.C, gen.D, p)
    Ru_dir, Ry = Rg[:, :ku], Rg[:, ku:]
    Ru = Ru_dir + Ry @ G[:, :ku]
    scale_u = np.linalg.norm(Ru_dir) + np.linalg.norm(Ry) * np.linalg.norm(G[:, :ku])
    return Ru, Ry @ G[:, ku:ku + kd], Ry @ G[:, ku + kd:], scale_u


def sample_points(rng, plant, gen, k=6):
    if gen.ts is not None:
        return np.exp(1j * rng.uniform(0.05, np.pi - 0.05, k)) * rng.uniform(0.8, 1.2, k)
    mags = np.abs(np.concatenate([np.linalg.eigvals(plant.A), gen.poles(), [1.0]]))
    sc = float(np.median(mags[mags > 0]))
    return sc * rng.uniform(0.1, 10, k) * np.exp(1j * rng.uniform(0.1, np.pi / 2, k))


def independent_u_decoupling(plant, gen, rng):
    worst = 0.0
    for p in sample_points(rng, plant, gen):
        Ru, _, _, sc = composed(plant, gen, p)
        worst = max(worst, np.linalg.norm(Ru) / max(sc, 1e-300))
    return worst
