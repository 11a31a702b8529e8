"""The ``plant`` section of a validated spec → :class:`~fdi_cli.model.plant.Plant`, with the ``disturbances``,
``faults`` and ``noise`` sections that give its channel groups (Ding 2008, Sec. 3.1–3.5).

Dimensions are checked against n, m, k_u, channel names and fault targets; a transfer-function plant is
realised in state space. Every error names the YAML path.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import SpecError
from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant
from fdi_cli.spec.limits import MAX_CHANNELS, MAX_STATES, STATES_LIMIT_NOTE
from fdi_cli.spec.schema import Context
from fdi_cli.spec.yamlio import format_path, parse_path


def check_shape(M, rows, cols, path, ctx, what):
    if M.shape != (rows, cols):
        raise ctx.error(path, f"{what}: expected a {rows}x{cols} matrix, got {M.shape[0]}x{M.shape[1]}")
    return M


def _names(given, count, prefix, path, ctx, what):
    if given is None:
        return tuple(f"{prefix}{i + 1}" for i in range(count))
    if len(given) != count:
        raise ctx.error(path, f"{len(given)} {what} names given but the model has {count} {what}")
    return tuple(given)


def build_plant(data: dict, ctx: Context) -> Plant:
    """The plant of a validated spec: state space (or a realised ``tf``), channel names, the disturbance groups,
    faults and noise (Ding 2008, Sec. 3.1–3.5); every defect raises the context's SpecError at its YAML path."""
    p = data["plant"]
    domain = p["domain"]
    if domain == "discrete" and p.get("ts") is None:
        raise ctx.error(("plant", "ts"), "missing: a discrete plant needs its sampling time ts > 0")
    ts = p.get("ts")
    A, B, C, D, tf_blocks = _state_space(data, ctx)
    n, m, ku = A.shape[0], C.shape[0], B.shape[1]
    if n > MAX_STATES:
        raise ctx.error(("plant", "tf" if tf_blocks or p.get("tf") is not None else "A"),
                        f"the model has {n} states; {STATES_LIMIT_NOTE}")
    for key, count, what in (("outputs", m, "outputs"), ("inputs", ku, "inputs")):
        _channels(count, ("plant", "C" if key == "outputs" else "B"), ctx, what)
    states = _names(p.get("states"), n, "x", ("plant", "states"), ctx, "state")
    inputs = _names(p.get("inputs"), ku, "u", ("plant", "inputs"), ctx, "input")
    outputs = _names(p.get("outputs"), m, "y", ("plant", "outputs"), ctx, "output")
    _unique_channels(states, inputs, outputs, ctx)
    Ed, Fd, groups = _disturbances(data, n, m, tf_blocks, ctx)
    Ef, Ff, faults = _faults(data, B, D, inputs, outputs, tf_blocks, ctx)
    Bw, Qw, Rv = _noise(data, n, m, ctx)
    x0 = p.get("x0")
    if x0 is not None and x0.size != n:
        raise ctx.error(("plant", "x0"), f"expected {n} entries (n states), got {x0.size}")
    return Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff, domain=domain, ts=ts,
                 states=states, inputs=inputs, outputs=outputs, disturbances=tuple(groups),
                 faults=tuple(faults), Bw=Bw, Qw=Qw, Rv=Rv, x0=x0)


def _state_space(data: dict, ctx: Context):
    """(A, B, C, D, tf_blocks) of the plant section: its matrices, or the realisation of its ``tf``."""
    p = data["plant"]
    tf_blocks = {}
    if p.get("tf") is not None:
        A, B, C, D, tf_blocks = _realise_tf(data, ctx)
    else:
        for key in ("A", "C"):
            if p.get(key) is None:
                raise ctx.error(("plant", key), f"missing required key '{key}' (or give 'tf')")
        A = p["A"]
        n = A.shape[0]
        C = p["C"]
        if C.shape[1] != n:
            raise ctx.error(("plant", "C"), f"expected {n} columns (n = {n} states from A), got {C.shape[1]}")
        m = C.shape[0]
        if p.get("B") is not None:
            B = p["B"]
            if B.shape[0] != n:
                raise ctx.error(("plant", "B"), f"expected {n} rows (n = {n} states from A), got {B.shape[0]}")
        else:
            nin = len(p["inputs"]) if p.get("inputs") is not None else 0
            if nin:
                raise ctx.error(("plant", "B"), f"missing: {nin} inputs are named but B is not given")
            B = np.zeros((n, 0))
        ku = B.shape[1]
        D = p["D"] if p.get("D") is not None else np.zeros((m, ku))
        check_shape(D, m, ku, ("plant", "D"), ctx, f"m = {m} outputs, k_u = {ku} inputs")
    return A, B, C, D, tf_blocks


def _disturbances(data: dict, n: int, m: int, tf_blocks: dict, ctx: Context):
    """(E_d, F_d, groups) of the ``disturbances`` section, one group per entry."""
    Ed_cols, Fd_cols, groups, col = [], [], [], 0
    for i, d in enumerate(data.get("disturbances") or []):
        path = ("disturbances", i)
        if d.get("tf") is not None:
            if not tf_blocks:
                raise ctx.error(path + ("tf",), "a disturbance transfer function needs the plant given as 'tf' too")
            Bd, Dd = tf_blocks[("disturbances", i)]
        else:
            if d.get("B") is None and d.get("D") is None:
                raise ctx.error(path, "expected B (state input columns) and/or D (output columns)")
            if tf_blocks:
                raise ctx.error(path, "the plant is given as a transfer function: give this disturbance as 'tf'")
            k = (d["B"] if d.get("B") is not None else d["D"]).shape[1]
            Bd = d["B"] if d.get("B") is not None else np.zeros((n, k))
            Dd = d["D"] if d.get("D") is not None else np.zeros((m, k))
            check_shape(Bd, n, k, path + ("B",), ctx, f"n = {n} states, {k} channel(s)")
            check_shape(Dd, m, k, path + ("D",), ctx, f"m = {m} outputs, {k} channel(s)")
        k = Bd.shape[1]
        bound = d.get("bound") or {}
        kind = next((b for b in ("l2", "peak") if bound.get(b) is not None), None)
        groups.append(DisturbanceGroup(d["name"], tuple(range(col, col + k)), kind,
                                       bound.get(kind) if kind else None, d.get("signal") or "random"))
        col += k
        Ed_cols.append(Bd)
        Fd_cols.append(Dd)
    _channels(col, ("disturbances",), ctx, "disturbance channels")
    Ed = np.hstack(Ed_cols) if Ed_cols else np.zeros((n, 0))
    Fd = np.hstack(Fd_cols) if Fd_cols else np.zeros((m, 0))
    return Ed, Fd, groups


def _faults(data: dict, B, D, inputs, outputs, tf_blocks: dict, ctx: Context):
    """(E_f, F_f, faults) of the ``faults`` section: additive faults are columns of E_f, F_f (in spec order),
    multiplicative faults carry their per-unit matrices."""
    n, m, ku = B.shape[0], D.shape[0], B.shape[1]
    Ef_cols, Ff_cols, faults = [], [], []
    for i, f in enumerate(data["faults"]):
        path = ("faults", i)
        kind = f["kind"]
        allowed = {"actuator": {"input"}, "sensor": {"output"}, "process": {"B", "D", "tf"},
                   "multiplicative": {"A", "B", "C", "D", "range"}}[kind]
        for key in ("input", "output", "A", "B", "C", "D", "tf", "range"):
            if f.get(key) is not None and key not in allowed:
                raise ctx.error(path + (key,), f"not used by a {kind} fault (allowed: {', '.join(sorted(allowed))})")
        if kind == "multiplicative":
            faults.append(_multiplicative_fault(f, path, n, m, ku, ctx))
            continue
        e, fcol, target = _additive_columns(f, i, B, D, inputs, outputs, tf_blocks, ctx)
        faults.append(Fault(f["name"], kind, len(Ef_cols), target=target))
        Ef_cols.append(e)
        Ff_cols.append(fcol)
    Ef = np.hstack(Ef_cols) if Ef_cols else np.zeros((n, 0))
    Ff = np.hstack(Ff_cols) if Ff_cols else np.zeros((m, 0))
    return Ef, Ff, faults


def _multiplicative_fault(f: dict, path: tuple, n: int, m: int, ku: int, ctx: Context) -> Fault:
    """A multiplicative fault: the plant is A + θ dA, … (Ding 2008, eq. 3.36)."""
    kind = f["kind"]
    mats = {}
    dims = {"A": (n, n), "B": (n, ku), "C": (m, n), "D": (m, ku)}
    for key, (r, c) in dims.items():
        if f.get(key) is not None:
            mats["d" + key] = check_shape(f[key], r, c, path + (key,), ctx, f"d{key} of the {key} matrix")
    if not mats:
        raise ctx.error(path, "a multiplicative fault needs at least one of A, B, C, D (the change per unit theta)")
    rng = f.get("range")
    if rng is not None and (rng.size != 2 or rng[0] > rng[1]):
        raise ctx.error(path + ("range",), "expected [min, max] with min <= max")
    return Fault(f["name"], kind, None, range=tuple(rng) if rng is not None else None, **mats)


def _additive_columns(f: dict, i: int, B, D, inputs, outputs, tf_blocks: dict, ctx: Context):
    """(E_f column n × 1, F_f column m × 1, target) of an actuator, sensor or process fault."""
    path, kind = ("faults", i), f["kind"]
    n, m = B.shape[0], D.shape[0]
    if kind == "actuator":
        if f.get("input") is None:
            raise ctx.error(path + ("input",), f"missing: an actuator fault names the input it adds to "
                            f"(one of {', '.join(inputs) or 'no inputs declared'})")
        if f["input"] not in inputs:
            raise ctx.error(path + ("input",), f"unknown input {f['input']!r}; plant inputs are "
                            f"{', '.join(inputs) or '(none)'}")
        j = inputs.index(f["input"])
        e, fcol, target = B[:, [j]], D[:, [j]], f["input"]
    elif kind == "sensor":
        if f.get("output") is None:
            raise ctx.error(path + ("output",), f"missing: a sensor fault names the output it adds to "
                            f"(one of {', '.join(outputs)})")
        if f["output"] not in outputs:
            raise ctx.error(path + ("output",), f"unknown output {f['output']!r}; plant outputs are "
                            f"{', '.join(outputs)}")
        j = outputs.index(f["output"])
        e, fcol, target = np.zeros((n, 1)), np.eye(m)[:, [j]], f["output"]
    else:  # process
        if f.get("tf") is not None:
            if not tf_blocks:
                raise ctx.error(path + ("tf",), "a fault transfer function needs the plant given as 'tf' too")
            e, fcol = tf_blocks[("faults", i)]
        else:
            if f.get("B") is None and f.get("D") is None:
                raise ctx.error(path, "a process fault needs B (state column) and/or D (output column)")
            if tf_blocks:
                raise ctx.error(path, "the plant is given as a transfer function: give this fault as 'tf'")
            e = f["B"] if f.get("B") is not None else np.zeros((n, 1))
            fcol = f["D"] if f.get("D") is not None else np.zeros((m, 1))
            check_shape(e, n, 1, path + ("B",), ctx, f"one column of n = {n} states")
            check_shape(fcol, m, 1, path + ("D",), ctx, f"one column of m = {m} outputs")
        target = None
    return e, fcol, target


def _noise(data: dict, n: int, m: int, ctx: Context):
    """(B_w, Q_w, R_v) of the ``noise`` section (None where not declared)."""
    Bw = Qw = Rv = None
    noise = data.get("noise") or {}
    if noise.get("process") is not None:
        pn = noise["process"]
        Qw = pn["covariance"]
        Bw = pn["B"] if pn.get("B") is not None else np.eye(n)
        if Bw.shape[0] != n:
            raise ctx.error(("noise", "process", "B"), f"expected {n} rows (n states), got {Bw.shape[0]}")
        _channels(Bw.shape[1], ("noise", "process", "B"), ctx, "process-noise channels")
        check_shape(Qw, Bw.shape[1], Bw.shape[1], ("noise", "process", "covariance"), ctx,
                    f"{Bw.shape[1]} noise channels")
        _check_covariance(Qw, ("noise", "process", "covariance"), ctx)
    if noise.get("measurement") is not None:
        Rv = noise["measurement"]["covariance"]
        check_shape(Rv, m, m, ("noise", "measurement", "covariance"), ctx, f"m = {m} outputs")
        _check_covariance(Rv, ("noise", "measurement", "covariance"), ctx)
    return Bw, Qw, Rv


def _channels(count, path, ctx, what):
    if count > MAX_CHANNELS:
        raise ctx.error(path, f"{count} {what}; at most {MAX_CHANNELS} are accepted")


def _unique_channels(states, inputs, outputs, ctx):
    seen = {}
    for key, names in (("states", states), ("inputs", inputs), ("outputs", outputs)):
        for i, nm in enumerate(names):
            if nm in seen:
                raise ctx.error(("plant", key, i), f"name {nm!r} is used twice (also in plant.{seen[nm]})")
            seen[nm] = key


def _check_covariance(M, path, ctx):
    if not np.allclose(M, M.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ctx.error(path, "a covariance must be symmetric")
    w = np.linalg.eigvalsh((M + M.T) / 2)
    if w.min() < -1e-12 * max(1.0, np.abs(w).max()):
        raise ctx.error(path, f"a covariance must be positive semidefinite (smallest eigenvalue {w.min():.3g})")


def located(exc, ctx: Context):
    """A :class:`~fdi_cli.errors.SpecError` raised at a path string (a model-layer check) located in the YAML."""
    return ctx.error(parse_path(exc.path), exc.message)


def _realise_tf(data, ctx):
    """Joint minimal realisation of [G_yu, G_yd (tf disturbances), G_yf (tf process faults)]
    (:func:`fdi_cli.model.transfer.realise`)."""
    from fdi_cli.model.transfer import realise, tf_entries

    p = data["plant"]
    paths = [("plant",)]
    paths += [("disturbances", i) for i, d in enumerate(data.get("disturbances") or []) if d.get("tf") is not None]
    paths += [("faults", i) for i, f in enumerate(data.get("faults") or [])
              if f.get("kind") == "process" and f.get("tf") is not None]
    tfs = [p["tf"]] + [data[path[0]][path[1]]["tf"] for path in paths[1:]]
    try:
        blocks, m = [], None
        for path, tf in zip(paths, tfs):
            num, den, _ = tf_entries(tf, format_path(path + ("tf",)), m)
            m = len(num)
            blocks.append((num, den))
        A, Bs, C, Ds = realise(blocks, p.get("ts") if p["domain"] == "discrete" else None, "plant.tf")
    except SpecError as exc:
        raise located(exc, ctx) from None
    out = dict(zip(paths, zip(Bs, Ds)))
    B, D = out.pop(("plant",))
    return A, B, C, D, out
