"""Design time of `uido` (Ding 2008, Alg. 6.12) and `uio` (Alg. 6.10) at n = 10, 50, 200 with k_d = 2,
m = 6 (seeded random continuous plants; fdi_cli design functions only, no pipeline/report).

Run:  .venv/bin/python bench/design_uio.py   (prints one line per method and size)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import random_plant  # noqa: E402

from fdi_cli.design.registry import get_method  # noqa: E402
from fdi_cli.errors import FdiError  # noqa: E402
from fdi_cli.model.options import validate_options  # noqa: E402


def run(method, plant, repeat):
    m = get_method(method)
    opts = validate_options(m.options, {}, "design", None)
    best, res, err = np.inf, None, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            res = m.design(plant, opts)
        except FdiError as exc:
            err = exc
        best = min(best, time.perf_counter() - t0)
    return best, res, err


def main():
    print(f"{'method':8s} {'n':>4s} {'m':>2s} {'kd':>2s} {'time [s]':>9s}  result")
    for n in (10, 50, 200):
        rng = np.random.default_rng(n)
        pl = random_plant(rng, n=n, m=6, ku=2, kd=2, kf=3)
        for method in ("uido", "uio"):
            t, res, err = run(method, pl, 3 if n < 200 else 1)
            if err is not None:
                info = f"{type(err).__name__}: {str(err)[:110]}"
            else:
                c = res.checks
                info = (f"order {res.generator.order}, R_d rel {c.get('Rd_relative', float('nan')):.1e}, "
                        f"R_u rel {c.get('known_input_decoupling', float('nan')):.1e}")
                if method == "uido":
                    info += f", s = {c['order_s']}"
            print(f"{method:8s} {n:4d} {6:2d} {2:2d} {t:9.3f}  {info}")


if __name__ == "__main__":
    main()
