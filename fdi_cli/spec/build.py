"""Validated YAML data → :class:`Spec` with its :class:`~fdi_cli.model.plant.Plant`.

The schema (:mod:`fdi_cli.spec.format`) has checked types and keys; this module checks everything
that needs the model: dimensions against n, m, k_u, channel names, fault targets, covariances,
scenario references. Every error names the YAML path.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant
from fdi_cli.spec.format import STATES_LIMIT_NOTE
from fdi_cli.spec.limits import MAX_CHANNELS, MAX_SAMPLES, MAX_SIMULATION_BYTES, MAX_STATES
from fdi_cli.spec.schema import Context


@dataclass
class DesignChoice:
    """One requested design: ``method`` None means "best applicable"."""

    method: str | None
    options: dict
    path: str
    label: str | None = None
    scaling: str = "fault-gain"  # design.scaling (fdi_cli.design.scaling)


@dataclass
class Controller:
    """Output feedback (Ding 2008, eq. 3.45), normalised to u = K y_m + Γ w in state space:

    x_c' = A x_c + B y_m + Bw w,   u = C x_c + D y_m + Dw w.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Bw: np.ndarray
    Dw: np.ndarray
    measured: tuple[int, ...]

    @property
    def nw(self) -> int:
        return self.Dw.shape[1]


@dataclass
class Spec:
    name: str
    plant: Plant
    designs: list[DesignChoice]
    evaluation: dict
    simulation: dict | None
    requirements: dict | None
    report: dict
    description: str = ""
    source: str = ""
    file: str | None = None
    controller: Controller | None = None
    uncertainty: dict | None = None
    nonlinear: dict | None = None
    warnings: list[str] = field(default_factory=list)
    context: Context | None = field(default=None, repr=False)

    @property
    def closed_loop(self) -> bool:
        return self.controller is not None


def build_spec(data: dict, ctx: Context) -> Spec:
    plant = _build_plant(data, ctx)
    warnings: list[str] = []
    controller = _build_controller(data.get("controller"), plant, ctx)
    if controller is not None:  # the loop the designs work in (fdi_cli.model.loop.controller_of)
        plant = replace(plant, meta={**plant.meta, "controller": controller})
    uncertainty = data.get("uncertainty")
    if uncertainty is not None:
        _check_uncertainty(uncertainty, plant, ctx)
        kind = next(k for k, v in uncertainty.items() if v is not None) if any(
            v is not None for v in uncertainty.values()) else None
        if kind is None:
            raise ctx.error(("uncertainty",), "expected one of norm_bounded, polytopic, stochastic, parametric, multimodel")
        uncertainty = {"kind": kind, **uncertainty[kind]}
        plant = replace(plant, meta={**plant.meta, "uncertainty": _typed_uncertainty(uncertainty, plant, ctx)})
    nonlinear = data["plant"].get("nonlinear")
    if nonlinear is not None:
        _check_nonlinear(nonlinear, plant, ctx)
        plant.meta["nonlinear_declared"] = True

    designs = _build_designs(data, ctx)
    evaluation = _build_evaluation(data.get("evaluation"), plant, ctx)
    simulation = data.get("simulation")
    if simulation is not None:
        _check_simulation(simulation, plant, controller, ctx, evaluation)
    requirements = data.get("requirements")
    if requirements is not None:
        _check_requirements(requirements, plant, simulation, ctx)
    report = data.get("report") or {"formats": ["html", "md", "json"]}
    return Spec(name=data["name"], plant=plant, designs=designs, evaluation=evaluation,
                simulation=simulation, requirements=requirements, report=report,
                description=data.get("description") or "", source=data.get("source") or "",
                file=ctx.file, controller=controller, uncertainty=uncertainty, nonlinear=nonlinear,
                warnings=warnings, context=ctx)


# ---- plant ----------------------------------------------------------------------------------------

def _shape(M, rows, cols, path, ctx, what):
    if M.shape != (rows, cols):
        raise ctx.error(path, f"{what}: expected a {rows}x{cols} matrix, got {M.shape[0]}x{M.shape[1]}")
    return M


def _names(given, count, prefix, path, ctx, what):
    if given is None:
        return tuple(f"{prefix}{i + 1}" for i in range(count))
    if len(given) != count:
        raise ctx.error(path, f"{len(given)} {what} names given but the model has {count} {what}")
    return tuple(given)


def _build_plant(data: dict, ctx: Context) -> Plant:
    p = data["plant"]
    domain = p["domain"]
    if domain == "discrete" and p.get("ts") is None:
        raise ctx.error(("plant", "ts"), "missing: a discrete plant needs its sampling time ts > 0")
    ts = p.get("ts")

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
        _shape(D, m, ku, ("plant", "D"), ctx, f"m = {m} outputs, k_u = {ku} inputs")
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

    # disturbances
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
            _shape(Bd, n, k, path + ("B",), ctx, f"n = {n} states, {k} channel(s)")
            _shape(Dd, m, k, path + ("D",), ctx, f"m = {m} outputs, {k} channel(s)")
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

    # faults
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
            mats = {}
            dims = {"A": (n, n), "B": (n, ku), "C": (m, n), "D": (m, ku)}
            for key, (r, c) in dims.items():
                if f.get(key) is not None:
                    mats["d" + key] = _shape(f[key], r, c, path + (key,), ctx, f"d{key} of the {key} matrix")
            if not mats:
                raise ctx.error(path, "a multiplicative fault needs at least one of A, B, C, D (the change per unit theta)")
            rng = f.get("range")
            if rng is not None and (rng.size != 2 or rng[0] > rng[1]):
                raise ctx.error(path + ("range",), "expected [min, max] with min <= max")
            faults.append(Fault(f["name"], kind, None, range=tuple(rng) if rng is not None else None, **mats))
            continue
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
                _shape(e, n, 1, path + ("B",), ctx, f"one column of n = {n} states")
                _shape(fcol, m, 1, path + ("D",), ctx, f"one column of m = {m} outputs")
            target = None
        faults.append(Fault(f["name"], kind, len(Ef_cols), target=target))
        Ef_cols.append(e)
        Ff_cols.append(fcol)
    Ef = np.hstack(Ef_cols) if Ef_cols else np.zeros((n, 0))
    Ff = np.hstack(Ff_cols) if Ff_cols else np.zeros((m, 0))

    # noise
    Bw = Qw = Rv = None
    noise = data.get("noise") or {}
    if noise.get("process") is not None:
        pn = noise["process"]
        Qw = pn["covariance"]
        Bw = pn["B"] if pn.get("B") is not None else np.eye(n)
        if Bw.shape[0] != n:
            raise ctx.error(("noise", "process", "B"), f"expected {n} rows (n states), got {Bw.shape[0]}")
        _channels(Bw.shape[1], ("noise", "process", "B"), ctx, "process-noise channels")
        _shape(Qw, Bw.shape[1], Bw.shape[1], ("noise", "process", "covariance"), ctx,
               f"{Bw.shape[1]} noise channels")
        _check_covariance(Qw, ("noise", "process", "covariance"), ctx)
    if noise.get("measurement") is not None:
        Rv = noise["measurement"]["covariance"]
        _shape(Rv, m, m, ("noise", "measurement", "covariance"), ctx, f"m = {m} outputs")
        _check_covariance(Rv, ("noise", "measurement", "covariance"), ctx)

    x0 = p.get("x0")
    if x0 is not None and x0.size != n:
        raise ctx.error(("plant", "x0"), f"expected {n} entries (n states), got {x0.size}")
    return Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff, domain=domain, ts=ts,
                 states=states, inputs=inputs, outputs=outputs, disturbances=tuple(groups),
                 faults=tuple(faults), Bw=Bw, Qw=Qw, Rv=Rv, x0=x0)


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


def _realise_tf(data, ctx):
    """Joint minimal realisation of [G_yu, G_yd (tf disturbances), G_yf (tf process faults)]."""
    p = data["plant"]
    blocks = [(("plant",), p["tf"])]
    for i, d in enumerate(data.get("disturbances") or []):
        if d.get("tf") is not None:
            blocks.append((("disturbances", i), d["tf"]))
    for i, f in enumerate(data.get("faults") or []):
        if f.get("kind") == "process" and f.get("tf") is not None:
            blocks.append((("faults", i), f["tf"]))
    nums, dens, widths, m = [], [], [], None
    for path, tf in blocks:
        num = tf["num"]
        rows = len(num)
        cols = {len(r) for r in num}
        if len(cols) != 1:
            raise ctx.error(path + ("tf", "num"), "rows have different lengths; expected num[i][j] for every output i, input j")
        cols = cols.pop()
        if m is None:
            m = rows
        elif rows != m:
            raise ctx.error(path + ("tf", "num"), f"expected {m} rows (outputs), got {rows}")
        den = tf["den"]
        if isinstance(den, np.ndarray):
            den_rows = [[den for _ in range(cols)] for _ in range(rows)]
        else:
            if len(den) != rows or any(len(r) != cols for r in den):
                raise ctx.error(path + ("tf", "den"), f"expected a common denominator or {rows}x{cols} denominators")
            den_rows = den
        for i in range(rows):
            for j in range(cols):
                dd = den_rows[i][j]
                if not np.any(dd != 0):
                    raise ctx.error(path + ("tf", "den"), "a denominator is zero")
                nn = np.trim_zeros(num[i][j], "f")
                dn = np.trim_zeros(dd, "f")
                if dn.size - 1 > MAX_STATES:
                    raise ctx.error(path + ("tf", "den"), f"a denominator of degree {dn.size - 1}; {STATES_LIMIT_NOTE}")
                if nn.size > dn.size:
                    raise ctx.error(path + ("tf", "num", i, j), "improper transfer function (numerator degree > denominator degree)")
        nums.append(num)
        dens.append(den_rows)
        widths.append(cols)
    full_num = [[list(blk[i][j]) for blk, w in zip(nums, widths) for j in range(w)] for i in range(m)]
    full_den = [[list(blk[i][j]) for blk, w in zip(dens, widths) for j in range(w)] for i in range(m)]
    ts = p.get("ts") if p["domain"] == "discrete" else 0
    import control

    try:
        G = control.tf(full_num, full_den, ts if ts else 0)
        sys = control.minreal(control.ss(G), verbose=False)
    except Exception as exc:  # control raises a zoo of types
        raise ctx.error(("plant", "tf"), f"cannot realise the transfer matrix: {exc}") from None
    A, Ball, C, Dall = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    out, col = {}, 0
    for (path, _), w in zip(blocks, widths):
        out[path] = (Ball[:, col:col + w], Dall[:, col:col + w])
        col += w
    B, D = out.pop(("plant",))
    return A, B, C, D, out


def _build_controller(c, plant: Plant, ctx) -> Controller | None:
    if c is None:
        return None
    path = ("controller",)
    if c.get("measured") is not None:
        bad = [nm for nm in c["measured"] if nm not in plant.outputs]
        if bad:
            raise ctx.error(path + ("measured",), f"unknown output(s) {', '.join(bad)}; plant outputs are {', '.join(plant.outputs)}")
        measured = tuple(plant.outputs.index(nm) for nm in c["measured"])
    else:
        measured = tuple(range(plant.m))
    p, ku = len(measured), plant.ku
    if ku == 0:
        raise ctx.error(path, "the plant has no inputs for a controller to drive")
    if c.get("tf") is not None:
        import control

        tf = c["tf"]
        den = tf["den"]
        den_rows = [[den] * len(tf["num"][0]) for _ in tf["num"]] if isinstance(den, np.ndarray) else den
        try:
            K = control.ss(control.tf([[list(x) for x in r] for r in tf["num"]],
                                      [[list(x) for x in r] for r in den_rows], plant.ts if plant.discrete else 0))
        except Exception as exc:
            raise ctx.error(path + ("tf",), f"cannot realise the controller: {exc}") from None
        Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in (K.A, K.B, K.C, K.D))
    else:
        if c.get("D") is None and c.get("C") is None:
            raise ctx.error(path, "expected a state space (A, B, C, D) or tf for the controller")
        Ac = c["A"] if c.get("A") is not None else np.zeros((0, 0))
        nc = Ac.shape[0]
        Bc = c["B"] if c.get("B") is not None else np.zeros((nc, p))
        Cc = c["C"] if c.get("C") is not None else np.zeros((ku, nc))
        Dc = c["D"] if c.get("D") is not None else np.zeros((ku, p))
    nc = Ac.shape[0]
    _shape(Bc, nc, p, path + ("B",), ctx, f"{nc} controller states, {p} measured outputs")
    _shape(Cc, ku, nc, path + ("C",), ctx, f"k_u = {ku} plant inputs, {nc} controller states")
    _shape(Dc, ku, p, path + ("D",), ctx, f"k_u = {ku} plant inputs, {p} measured outputs")
    if c.get("feedback", "negative") == "negative":
        for key in ("Bw", "Dw"):
            if c.get(key) is not None:
                raise ctx.error(path + (key,), "only used with feedback: positive (negative feedback drives K with w - y)")
        return Controller(Ac, -Bc, Cc, -Dc, Bc.copy(), Dc.copy(), measured)
    Dw = c["Dw"] if c.get("Dw") is not None else np.eye(ku)
    if Dw.shape[0] != ku:
        raise ctx.error(path + ("Dw",), f"expected {ku} rows (plant inputs), got {Dw.shape[0]}")
    Bw = c["Bw"] if c.get("Bw") is not None else np.zeros((nc, Dw.shape[1]))
    _shape(Bw, nc, Dw.shape[1], path + ("Bw",), ctx, f"{nc} controller states, {Dw.shape[1]} references")
    return Controller(Ac, Bc, Cc, Dc, Bw, Dw, measured)


def _check_uncertainty(u, plant: Plant, ctx):
    n, m, ku, kd = plant.n, plant.m, plant.ku, plant.kd
    if u.get("norm_bounded") is not None:
        nb, path = u["norm_bounded"], ("uncertainty", "norm_bounded")
        E = nb["E"]
        if E.shape[0] != n:
            raise ctx.error(path + ("E",), f"expected {n} rows (n states), got {E.shape[0]}")
        i = E.shape[1]
        if nb.get("F") is not None:
            _shape(nb["F"], m, i, path + ("F",), ctx, f"m = {m} outputs, {i} columns like E")
        j = None
        for key, cols in (("G", n), ("H", ku), ("J", kd)):
            M = nb.get(key)
            if M is None:
                continue
            if M.shape[1] != cols:
                raise ctx.error(path + (key,), f"expected {cols} columns, got {M.shape[1]}")
            if j is None:
                j = M.shape[0]
            elif M.shape[0] != j:
                raise ctx.error(path + (key,), f"expected {j} rows like the other factors, got {M.shape[0]}")
        if j is None:
            raise ctx.error(path, "expected at least one of G, H, J (the factor Delta multiplies)")
    if u.get("polytopic") is not None:
        path = ("uncertainty", "polytopic", "vertices")
        dims = {"A": (n, n), "B": (n, ku), "C": (m, n), "D": (m, ku), "Ed": (n, kd), "Fd": (m, kd)}
        for v, vert in enumerate(u["polytopic"]["vertices"]):
            if all(vert.get(k) is None for k in dims):
                raise ctx.error(path + (v,), "a vertex needs at least one matrix")
            for key, (r, c) in dims.items():
                if vert.get(key) is not None:
                    _shape(vert[key], r, c, path + (v, key), ctx, f"vertex {key}")
    if u.get("stochastic") is not None:
        path = ("uncertainty", "stochastic", "terms")
        dims = {"A": (n, n), "B": (n, ku), "C": (m, n), "D": (m, ku), "Ed": (n, kd), "Fd": (m, kd)}
        for t, term in enumerate(u["stochastic"]["terms"]):
            if term.get("variance") is None and term.get("std") is None:
                raise ctx.error(path + (t,), "missing: the term's variance (or std)")
            if all(term.get(k) is None for k in dims):
                raise ctx.error(path + (t,), "a term needs at least one matrix")
            for key, (r, c) in dims.items():
                if term.get(key) is not None:
                    _shape(term[key], r, c, path + (t, key), ctx, f"term {key}")


def _typed_uncertainty(uncertainty: dict, plant: Plant, ctx):
    """The typed uncertainty object (fdi_cli.model.uncertainty), its errors located in the YAML."""
    from fdi_cli.errors import SpecError
    from fdi_cli.model.uncertainty import from_spec

    try:
        return from_spec(uncertainty, plant)
    except SpecError as exc:  # "uncertainty.parametric.parameters[0].A" -> YAML path with line
        parts = []
        for name, idx in re.findall(r"([^.\[\]]+)|\[(\d+)\]", exc.path):
            parts.append(int(idx) if idx else name)
        raise ctx.error(tuple(parts), exc.message) from None


def _check_nonlinear(nl, plant: Plant, ctx):
    """Names, whitelist, arity, limits and constant parts of every expression, compiled exactly as the
    simulator compiles them (:class:`~fdi_cli.model.expressions.ExpressionSystem`)."""
    from fdi_cli.model.expressions import ExpressionError, ExpressionSystem

    path = ("plant", "nonlinear")
    for key, names in (("dynamics", plant.states), ("outputs", plant.outputs)):
        given = set(nl[key])
        missing = [s for s in names if s not in given]
        extra = [s for s in given if s not in names]
        if missing:
            raise ctx.error(path + (key,), f"missing expression(s) for {', '.join(missing)}")
        if extra:
            raise ctx.error(path + (key, extra[0]), f"not a plant {'state' if key == 'dynamics' else 'output'} "
                            f"(expected {', '.join(names)})")
    known = set(plant.states) | set(plant.inputs) | set(plant.fault_names) | set(plant.disturbance_channels)
    known |= {"t"}
    targets = {(key, name): expr for key in ("dynamics", "outputs") for name, expr in nl[key].items()}
    try:
        ExpressionSystem(nl.get("definitions") or {}, targets, known, nl.get("parameters") or {})
    except ExpressionError as exc:
        where = ("definitions", exc.source[1]) if exc.source[0] == "definitions" else exc.source[1]
        raise ctx.error(path + where, str(exc)) from None
    op = nl.get("operating_point")
    if op is not None:
        if op["x"].size != plant.n:
            raise ctx.error(path + ("operating_point", "x"), f"expected {plant.n} entries (n states)")
        if op["u"].size != plant.ku:
            raise ctx.error(path + ("operating_point", "u"), f"expected {plant.ku} entries (inputs)")


def _build_designs(data, ctx) -> list[DesignChoice]:
    from fdi_cli.design.registry import is_method_name, unknown_method_message

    entries = [(("design",), data["design"])] if data.get("design") is not None else []
    if data.get("designs") is not None:
        entries = [(("designs", i), d) for i, d in enumerate(data["designs"])]
    if not entries:
        entries = [(("design",), {"method": None, "options": None, "name": None})]
    out = []
    for path, d in entries:
        method = d.get("method")
        if method is not None and not is_method_name(method):
            raise ctx.error(path + ("method",), unknown_method_message(method))
        out.append(DesignChoice(method, dict(d.get("options") or {}), ".".join(str(p) for p in path),
                                d.get("name"), d.get("scaling") or "fault-gain"))
    return out


def _build_evaluation(ev, plant: Plant, ctx) -> dict:
    ev = dict(ev or {"function": "rms", "window": None, "threshold": None})
    ev["function"] = ev.get("function") or "rms"
    th = dict(ev.get("threshold") or {"method": "norm"})
    th["method"] = th.get("method") or "norm"
    th["margin"] = th.get("margin") or 1.0
    if th["method"] == "simulation" and th.get("far") is None:
        th["far"] = 0.01
    if th["method"] == "norm" and th.get("far") is not None:
        raise ctx.error(("evaluation", "threshold", "far"),
                        "a norm-based threshold has no FAR parameter (it bounds the fault-free residual); "
                        "use method: simulation for a FAR target")
    th["far_per"] = th.get("far_per") or "run"
    _check_far_per(th, ctx)
    ev["threshold"] = th
    return ev


def _check_far_per(th: dict, ctx) -> None:
    """``far_per: sample`` only for a threshold method that sets a per-sample level (exit 2 at the key)."""
    from fdi_cli.evaluation.registry import get_threshold

    accepted = get_threshold(th["method"]).far_per
    if th.get("far_per") == "sample" and "sample" not in accepted:
        raise ctx.error(("evaluation", "threshold", "far_per"),
                        f"threshold method {th['method']} " + ("sets its FAR per run only (far_per: run)" if accepted
                                                               else "takes no FAR target"))


def simulation_bytes(plant: Plant, runs: int, samples: float) -> float:
    """Estimated memory [bytes] of the Monte Carlo arrays of :mod:`fdi_cli.simulate.montecarlo`: per run
    and sample the random inputs (disturbance, process and measurement noise channels), the outputs y
    and the residuals (about one per output) and u (nonlinear simulation), 8 bytes each."""
    q = plant.Bw.shape[1] if plant.Bw is not None else 0
    channels = plant.kd + q + (plant.m if plant.Rv is not None else 0) + 2 * plant.m + plant.ku + plant.n
    return 8.0 * runs * (samples + 1) * max(channels, 1)


def _check_simulation(sim, plant: Plant, controller, ctx, evaluation=None):
    path = ("simulation",)
    if plant.ts is None:
        raise ctx.error(("plant", "ts"), "missing: simulation needs a sampling time ts > 0 for the continuous plant")
    if sim.get("plant") == "nonlinear" and plant.meta.get("nonlinear_declared") is not True:
        raise ctx.error(path + ("plant",), "simulating the nonlinear plant needs a plant.nonlinear section")
    duration = sim["duration"]
    if duration / plant.ts < 2:
        raise ctx.error(path + ("duration",), f"shorter than two samples (ts = {plant.ts})")
    window = (evaluation or {}).get("window")
    if window is not None and window > duration:
        raise ctx.error(("evaluation", "window"), f"{window:g} s is longer than the simulated run "
                        f"(simulation.duration = {duration:g} s): the evaluation would never see a full window")
    samples = duration / plant.ts
    if samples > MAX_SAMPLES:
        raise ctx.error(path + ("duration",), f"{samples:.3g} samples at ts = {plant.ts}; at most {MAX_SAMPLES} "
                        "per run (shorten the duration or lengthen ts)")
    th_runs = ((evaluation or {}).get("threshold") or {}).get("runs")
    for where, runs in ((path + ("runs",), sim["runs"]), (("evaluation", "threshold", "runs"), th_runs)):
        if runs is not None and simulation_bytes(plant, runs, samples) > MAX_SIMULATION_BYTES:
            raise ctx.error(where, f"{runs} runs of {int(samples) + 1} samples need about "
                            f"{simulation_bytes(plant, runs, samples) / 1024 ** 3:.3g} GiB for the Monte "
                            f"Carlo signals; at most {MAX_SIMULATION_BYTES / 1024 ** 3:g} GiB (lower runs, or "
                            "shorten the duration or lengthen ts)")
    nu = controller.nw if controller is not None else plant.ku
    what = "references w" if controller is not None else "inputs"
    inp = sim.get("input") or {"kind": "zero"}
    sim["input"] = inp
    kind = inp.get("kind") or "zero"
    inp["kind"] = kind
    ipath = path + ("input",)
    needs = {"zero": [], "step": ["value"], "sine": ["amplitude", "frequency"], "prbs": ["amplitude", "period"],
             "table": ["time", "values"]}[kind]
    for key in needs:
        if inp.get(key) is None:
            raise ctx.error(ipath + (key,), f"missing: input kind {kind} needs {', '.join(needs)}")
    for key in ("value", "amplitude", "offset"):
        v = inp.get(key)
        if v is not None and v.size not in (1, nu):
            raise ctx.error(ipath + (key,), f"expected 1 or {nu} entries ({nu} {what}), got {v.size}")
    if kind != "zero" and nu == 0:
        raise ctx.error(ipath + ("kind",), "the plant has no known inputs to drive")
    if kind == "table":
        t, vals = inp["time"], inp["values"]
        if np.any(np.diff(t) <= 0):
            raise ctx.error(ipath + ("time",), "expected strictly increasing times")
        if vals.shape != (t.size, nu):
            raise ctx.error(ipath + ("values",), f"expected {t.size}x{nu} (one row per time, one column per input), "
                            f"got {vals.shape[0]}x{vals.shape[1]}")
    for i, sc in enumerate(sim.get("scenarios") or []):
        spath = path + ("scenarios", i)
        if sc["fault"] not in plant.fault_names:
            raise ctx.error(spath + ("fault",), f"unknown fault {sc['fault']!r}; faults are {', '.join(plant.fault_names)}")
        if sc["start"] >= duration:
            raise ctx.error(spath + ("start",), f"the fault starts at or after the end of the simulation ({duration})")
        shape = sc.get("shape") or "step"
        sc["shape"] = shape
        req = {"step": ["magnitude"], "sine": ["magnitude", "frequency"], "pulse": ["magnitude", "duration"],
               "ramp": []}[shape]
        for key in req:
            if sc.get(key) is None:
                raise ctx.error(spath + (key,), f"missing: a {shape} fault needs {', '.join(req)}")
        if shape == "ramp" and sc.get("slope") is None and (sc.get("magnitude") is None or sc.get("duration") is None):
            raise ctx.error(spath + ("slope",), "missing: a ramp needs slope, or magnitude and duration")


def _check_requirements(req, plant, sim, ctx):
    scen = {s["name"] for s in (sim or {}).get("scenarios") or []}
    for what in ("fdr", "max_delay"):
        if isinstance(req.get(what), dict):
            for key in req[what]:
                if key not in scen and key not in plant.fault_names:
                    raise ctx.error(("requirements", what, key), f"not a scenario or fault name (scenarios: "
                                    f"{', '.join(sorted(scen)) or 'none'}; faults: {', '.join(plant.fault_names)})")
    fdr = req.get("fdr")
    if (fdr is not None or req.get("max_delay") is not None or req.get("far") is not None) and sim is None:
        raise ctx.error(("requirements",), "requirements need a simulation section to be assessed")
