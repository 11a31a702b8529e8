"""JSON helpers: numpy → plain Python, the versions that make a run reproducible, and result.json of a
pipeline outcome."""

from __future__ import annotations

import math


def jsonable(x):
    """numpy → plain Python (NaN → None; ±∞ stay floats for the report: :func:`finite_json` writes them)."""
    import numpy as np

    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        if np.iscomplexobj(x):
            return [[float(z.real), float(z.imag)] for z in x.ravel()] if x.ndim == 1 else jsonable(x.tolist())
        if x.dtype.kind in "biu" or (x.dtype.kind == "f" and not np.isnan(x).any()):
            return x.tolist()  # plain Python numbers already, nothing to replace (a generator's matrices at size)
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, float):
        return None if math.isnan(x) else x  # ±inf stays a float until finite_json
    return x


def finite_json(x):
    """The JSON text's form of a :func:`jsonable` object: every ±∞ becomes ``null`` and, in a top-level object,
    ``infinite`` (``negative_infinite``) lists the JSON Pointers (RFC 6901) of those values, e.g.
    ``"/design/indices/Rd_h2"``; a field never mixes numbers and strings. Other values are unchanged."""
    found = {1: [], -1: []}

    def walk(v, path):
        if isinstance(v, dict):
            return {k: walk(w, f"{path}/{str(k).replace('~', '~0').replace('/', '~1')}") for k, w in v.items()}
        if isinstance(v, list):  # finite numbers as they are: a pointer is formed only for what needs one
            return [w if type(w) is int or (type(w) is float and not math.isinf(w)) else walk(w, f"{path}/{i}")
                    for i, w in enumerate(v)]
        if isinstance(v, float) and math.isinf(v):
            found[1 if v > 0 else -1].append(path)
            return None
        return v

    out = walk(x, "")
    if isinstance(out, dict):
        for key, sign in (("infinite", 1), ("negative_infinite", -1)):
            if found[sign]:
                out[key] = found[sign]
    return out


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


#: design matrices (L, V, …) up to this many entries go into result.json (the full generator: ``fdi export``)
MATRIX_JSON_MAX = 400


def design_json(d) -> dict:
    """One design of a pipeline outcome (a ``DesignOutcome``) as JSON."""
    import numpy as np

    g = d.result.generator
    poles = g.system.poles()
    return jsonable({
        "label": d.label, "method": g.method, "options": g.options, "order": g.order,
        "domain": g.domain, "ts": g.system.ts,
        "poles": [[float(p.real), float(p.imag)] for p in poles], "stable": g.system.is_stable(),
        "residuals": list(g.residuals), "groups": g.groups, "signatures": g.signatures, "estimates": g.estimates,
        "indices": d.result.indices, "checks": d.result.checks,
        "matrices": {k: v for k, v in g.matrices.items() if np.size(v) <= MATRIX_JSON_MAX},
        "warnings": d.result.warnings, "notes": d.result.notes, "smallest_detectable": d.smallest_detectable,
        "scaling": d.scaling,
    })


def result_json(out, report_paths: dict | None = None) -> dict:
    """result.json of a pipeline ``Outcome``."""
    spec = out.spec
    res = {
        "spec": spec.name,
        "spec_file": spec.file,
        "design": design_json(out.primary),
        "designs": [design_json(d) for d in out.designs],
        "check": out.check,
        "threshold": out.threshold,
        "assessment": out.assessment,
        "requirements": out.requirements["items"] if out.requirements else [],
        "requirements_met": bool(out.requirements["met"]) if out.requirements else True,
        "requirements_declared": bool(out.requirements["declared"]) if out.requirements else False,
        "requirements_qualified": list(out.requirements.get("qualified", [])) if out.requirements else [],
        "requirements_assessable": bool(out.requirements.get("assessable", True)) if out.requirements else True,
        "warnings": out.warnings,
        "integrated_comparison": out.comparison,
        "design_selection": out.selection,
        "report": report_paths or {},
        "versions": versions(),
    }
    return jsonable(res)
