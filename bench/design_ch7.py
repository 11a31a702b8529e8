"""Design-time benchmark for the Ch. 7 methods (Ding 2008, Sec. 7.9–7.10).

* ``unified`` (one filter Riccati equation + verification: residual, co-inner check, claimed H∞/H−
  of V N̂_f) on random stable CT plants with n = 50, 200, 500 (m = 3, k_d = 4, k_f = 2);
* the LMI computations (H− index by Thm 7.13, H∞ by the BRL, Clarabel) for n = 10, 20, 40.

Prints the times and the empirical growth exponent (log-log slope) between successive sizes.
Run:  .venv/bin/python bench/design_ch7.py
"""

from __future__ import annotations

import math
import time

import numpy as np


def random_plant(rng, n, m=3, kd=4, kf=2):
    from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant

    A = rng.standard_normal((n, n)) / math.sqrt(n)
    A = A - (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    faults = tuple(Fault(f"f{i + 1}", "process", i) for i in range(kf))
    dist = tuple(DisturbanceGroup(f"d{i + 1}", (i,)) for i in range(kd))
    return Plant(A=A, B=rng.standard_normal((n, 1)), C=rng.standard_normal((m, n)), D=np.zeros((m, 1)),
                 Ed=rng.standard_normal((n, kd)), Fd=rng.standard_normal((m, kd)), Ef=rng.standard_normal((n, kf)),
                 Ff=rng.standard_normal((m, kf)), faults=faults, disturbances=dist,
                 states=tuple(f"x{i}" for i in range(n)), inputs=("u",), outputs=tuple(f"y{i}" for i in range(m)))


def timed(fn, repeat=1):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def slopes(ns, ts):
    return [math.log(ts[i + 1] / ts[i]) / math.log(ns[i + 1] / ns[i]) for i in range(len(ns) - 1)]


def main():
    from fdi_cli.design.registry import get_method
    from fdi_cli.numerics.hminus import hinf_lmi, hminus_lmi
    from fdi_cli.numerics.statespace import SS

    rng = np.random.default_rng(2008)
    meth = get_method("unified")
    ns, tt, ta = [50, 200, 500], [], []
    print("unified (Thm 7.16): n, applies-check [s], design [s], riccati residual, coinner error")
    for n in ns:
        p = random_plant(rng, n)
        t_app, reason = timed(lambda p=p: meth.applies(p))
        assert reason is None, reason
        t_des, r = timed(lambda p=p: meth.design(p, {}))
        tt.append(t_des)
        ta.append(t_app)
        print(f"  n = {n:4d}: applies {t_app:8.3f}  design {t_des:8.3f}  "
              f"res {r.checks['riccati_relative_residual']:.1e}  coinner {r.checks['coinner_error_VNd']:.1e}")
    print("  growth exponent (design):", ", ".join(f"{s:.2f}" for s in slopes(ns, tt)))
    print("  growth exponent (applies):", ", ".join(f"{s:.2f}" for s in slopes(ns, ta)))

    ns2, th, tb = [10, 20, 40], [], []
    print("LMIs (Clarabel): n, H− LMI Thm 7.13 case I [s], H∞ BRL Lemma 7.8 [s]")
    for n in ns2:
        A = rng.standard_normal((n, n)) / math.sqrt(n)
        A = A - (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
        sys = SS(A, rng.standard_normal((n, 2)), rng.standard_normal((3, n)), rng.standard_normal((3, 2)))
        t1, r1 = timed(lambda sys=sys: hminus_lmi(sys, "injective"))
        t2, r2 = timed(lambda sys=sys: hinf_lmi(sys))
        th.append(t1)
        tb.append(t2)
        print(f"  n = {n:3d}: H− {t1:7.3f} ({r1['solver']}, {r1['value']:.5g})  H∞ {t2:7.3f} ({r2['solver']}, {r2['value']:.5g})")
    print("  growth exponent (H− LMI):", ", ".join(f"{s:.2f}" for s in slopes(ns2, th)))
    print("  growth exponent (BRL):", ", ".join(f"{s:.2f}" for s in slopes(ns2, tb)))


if __name__ == "__main__":
    main()
