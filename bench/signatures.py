"""Benchmark: normal rank and achievable-signature generation for n = 100, m = 10, 12 faults.

4096 fault subsets (2^12). Prints the times; target < 10 s for the signature generation.
Run:  .venv/bin/python bench/signatures.py
"""
import time

import numpy as np

from fdi_cli.analysis.channels import ScaledPlant
from fdi_cli.analysis.signatures import fault_signatures
from fdi_cli.model.plant import Fault, Plant
from fdi_cli.numerics.zeros import normal_rank


def main(n=100, m=10, kf=12, kd=2, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    B, C = rng.standard_normal((n, 2)), rng.standard_normal((m, n))
    Ed = rng.standard_normal((n, kd))
    Ef, Ff = rng.standard_normal((n, kf)), np.zeros((m, kf))
    Ff[:, :3] = np.eye(m)[:, :3]  # three sensor faults
    faults = tuple(Fault(name=f"f{i}", kind="process", column=i) for i in range(kf))
    P = Plant(A=A, B=B, C=C, D=np.zeros((m, 2)), Ed=Ed, Fd=np.zeros((m, kd)), Ef=Ef, Ff=Ff, faults=faults)
    t0 = time.perf_counter()
    nr = normal_rank((A, np.hstack([Ef, Ed]), C, np.hstack([Ff, np.zeros((m, kd))])))
    t1 = time.perf_counter()
    sig = fault_signatures(ScaledPlant(P))
    t2 = time.perf_counter()
    print(f"n={n} m={m} faults={kf} subsets={sig.enumerated}")
    print(f"normal rank [G_f G_d] = {nr.rank} (Rosenbrock cross-checked): {t1 - t0:.3f} s")
    print(f"signatures: {len(sig.weak)} weak, {len(sig.strong)} strong: {t2 - t1:.3f} s (target < 10 s)")
    print(f"margins: {sig.margins}")


if __name__ == "__main__":
    main()
