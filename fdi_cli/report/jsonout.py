"""JSON helpers: numpy → plain Python, and the versions that make a run reproducible."""

from __future__ import annotations

import math


def jsonable(x):
    import numpy as np

    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        if np.iscomplexobj(x):
            return [[float(z.real), float(z.imag)] for z in x.ravel()] if x.ndim == 1 else jsonable(x.tolist())
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, float):
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    return x


def versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    import fdi_cli

    out = {"fdi": fdi_cli.__version__}
    for pkg in ("numpy", "scipy", "control", "cvxpy", "slycot"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out
