"""The model sections of a validated spec beside the plant: ``controller`` (output feedback, Ding 2008,
eq. 3.45), ``uncertainty`` (Ch. 8: norm-bounded, polytopic, stochastic, parametric, multimodel) and
``plant.nonlinear`` (the nonlinear model used in simulation). Every error names the YAML path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.model.plant import Plant
from fdi_cli.spec.plant_section import check_shape, located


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


def build_controller(c, plant: Plant, ctx) -> Controller | None:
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
        except Exception as exc:  # boundary: python-control raises a zoo of types; reported as a SpecError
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
    check_shape(Bc, nc, p, path + ("B",), ctx, f"{nc} controller states, {p} measured outputs")
    check_shape(Cc, ku, nc, path + ("C",), ctx, f"k_u = {ku} plant inputs, {nc} controller states")
    check_shape(Dc, ku, p, path + ("D",), ctx, f"k_u = {ku} plant inputs, {p} measured outputs")
    if c.get("feedback", "negative") == "negative":
        for key in ("Bw", "Dw"):
            if c.get(key) is not None:
                raise ctx.error(path + (key,), "only used with feedback: positive (negative feedback drives K with w - y)")
        return Controller(Ac, -Bc, Cc, -Dc, Bc.copy(), Dc.copy(), measured)
    Dw = c["Dw"] if c.get("Dw") is not None else np.eye(ku)
    if Dw.shape[0] != ku:
        raise ctx.error(path + ("Dw",), f"expected {ku} rows (plant inputs), got {Dw.shape[0]}")
    Bw = c["Bw"] if c.get("Bw") is not None else np.zeros((nc, Dw.shape[1]))
    check_shape(Bw, nc, Dw.shape[1], path + ("Bw",), ctx, f"{nc} controller states, {Dw.shape[1]} references")
    return Controller(Ac, Bc, Cc, Dc, Bw, Dw, measured)


def check_uncertainty(u, plant: Plant, ctx):
    n, m, ku, kd = plant.n, plant.m, plant.ku, plant.kd
    if u.get("norm_bounded") is not None:
        nb, path = u["norm_bounded"], ("uncertainty", "norm_bounded")
        E = nb["E"]
        if E.shape[0] != n:
            raise ctx.error(path + ("E",), f"expected {n} rows (n states), got {E.shape[0]}")
        i = E.shape[1]
        if nb.get("F") is not None:
            check_shape(nb["F"], m, i, path + ("F",), ctx, f"m = {m} outputs, {i} columns like E")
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
                    check_shape(vert[key], r, c, path + (v, key), ctx, f"vertex {key}")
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
                    check_shape(term[key], r, c, path + (t, key), ctx, f"term {key}")


def typed_uncertainty(uncertainty: dict, plant: Plant, ctx):
    """The typed uncertainty object (fdi_cli.model.uncertainty), its errors located in the YAML."""
    from fdi_cli.errors import SpecError
    from fdi_cli.model.uncertainty import from_spec

    try:
        return from_spec(uncertainty, plant)
    except SpecError as exc:  # "uncertainty.parametric.parameters[0].A" -> YAML path with line
        raise located(exc, ctx) from None


def check_nonlinear(nl, plant: Plant, ctx):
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
