"""Benchmark plants for the analysis tests (matrices from the Ch. 1-4 / 5-6 digests)."""
import numpy as np

from fdi_cli.model.plant import Fault, Plant

TANK_A = np.array([[-0.0085, 0, 0.0085], [0, -0.0195, 0.0084], [0.0085, 0.0084, -0.0169]])
TANK_B = np.array([[0.0065, 0], [0, 0.0065], [0, 0]])
TANK_AI = [np.diag([-0.0214, 0, 0]), np.diag([0, 0.0371, 0]), np.diag([0, 0, -0.0262]),
           np.array([[-0.0085, 0, 0.0085], [0, 0, 0], [0.0085, 0, -0.0085]]), np.diag([0, 0.0111, 0]),
           np.array([[0, 0, 0], [0, -0.0084, 0.0084], [0, 0.0084, -0.0084]])]


def plant(A, B, C, D=None, Ed=None, Fd=None, Ef=None, Ff=None, faults=None, mult=(), domain="continuous", ts=None):
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, -1)
    C = np.asarray(C, float).reshape(-1, n)
    m, ku = C.shape[0], B.shape[1]
    D = np.zeros((m, ku)) if D is None else np.asarray(D, float).reshape(m, ku)
    Ed = np.zeros((n, 0)) if Ed is None else np.asarray(Ed, float).reshape(n, -1)
    Fd = np.zeros((m, Ed.shape[1])) if Fd is None else np.asarray(Fd, float).reshape(m, -1)
    Ef = np.zeros((n, 0)) if Ef is None else np.asarray(Ef, float).reshape(n, -1)
    Ff = np.zeros((m, Ef.shape[1])) if Ff is None else np.asarray(Ff, float).reshape(m, -1)
    if faults is None:
        faults = [Fault(name=f"f{i + 1}", kind="process", column=i) for i in range(Ef.shape[1])]
    faults = list(faults) + list(mult)
    return Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff, faults=tuple(faults), domain=domain, ts=ts)


def three_tank(multiplicative=True, **kw):
    Ef = np.hstack([np.zeros((3, 3)), TANK_B])
    Ff = np.hstack([np.eye(3), np.zeros((3, 2))])
    faults = [Fault(name=f"f{i + 1}", kind="sensor" if i < 3 else "actuator", column=i) for i in range(5)]
    mult = [Fault(name=f"theta_A{i + 1}", kind="multiplicative", dA=Ai) for i, Ai in enumerate(TANK_AI)] if multiplicative else []
    return plant(TANK_A, TANK_B, np.eye(3), Ef=Ef, Ff=Ff, faults=faults, mult=mult, **kw)


EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_B = np.array([[3.3973e4], [0], [0], [0], [0]])
EHSA_C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
EHSA_Ed = np.array([[0], [-1 / 7], [0], [0], [0]])


def ehsa():
    Ef = np.hstack([EHSA_B, np.zeros((5, 2))])
    Ff = np.hstack([np.zeros((2, 1)), np.eye(2)])
    faults = [Fault(name="f1", kind="actuator", column=0), Fault(name="f2", kind="sensor", column=1),
              Fault(name="f3", kind="sensor", column=2)]
    return plant(EHSA_A, EHSA_B, EHSA_C, Ed=EHSA_Ed, Ef=Ef, Ff=Ff, faults=faults)


LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_B = np.array([[0], [0], [-6.1343], [84.303]])
LIP_C = np.eye(4)[:3]


def lip100():
    Ef = np.hstack([LIP_B, np.zeros((4, 3))])
    Ff = np.hstack([np.zeros((3, 1)), np.eye(3)])
    faults = [Fault(name="f_A", kind="actuator", column=0)] + [Fault(name=f"f_S{i}", kind="sensor", column=i) for i in (1, 2, 3)]
    return plant(LIP_A, LIP_B, LIP_C, Ed=LIP_B, Ef=Ef, Ff=Ff, faults=faults)
