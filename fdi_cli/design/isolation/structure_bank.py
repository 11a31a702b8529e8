"""A bank of residuals for a given structure matrix (Ding 2008, Ch. 13, Sec. 13.1.2; the nullspace
synthesis of Varga 2017, *Solving Fault Diagnosis Problems*, Sec. 5.4, "EFDISYN").

Method
------
* ``structure-bank`` — option ``structure``: one row of 0/1 per residual, one column per additive fault
  in spec order. Row i asks for a residual insensitive to d and to the faults marked 0 and sensitive to
  those marked 1 (strongly at DC, or at the frequencies of ``strong``, when asked). For each row the
  nullspace core (:mod:`fdi_cli.numerics.nullspace`) builds a minimal basis of the left nullspace of
  [G_u G_d G_0; I 0 0] (G_0: the 0-fault columns) by orthogonal compressions, and its least-order
  scalar row that sees every 1-fault, realised directly in state space from the Luenberger conditions of
  the d-free subsystem (:mod:`fdi_cli.numerics.nullspace_rows`) with stable poles (option ``poles`` for
  every row, ``row_poles`` per row; default: the stable mirror of basis modes spread over their
  magnitudes). Among the rows of that order the one maximising the smallest 1-fault gain is chosen
  (strongly at λ₀ when asked; the criterion, its value, the unoptimised value and the dual bound are in
  ``checks.rows[i].maximin``).

Feasibility of a row is decided by ranks (reported for the rows that fail): the residual space has
dimension q = m − rank[G_d G_0] (normal ranks), and a 1-fault f is visible iff
rank[G_d G_0 G_f] > rank[G_d G_0], i.e. iff the stabilised basis has a nonzero transfer from f; strongly
at λ₀ iff its gain at λ₀ is nonzero (the basis is a minimal basis, so this is the pointwise rank test).
Rows that no residual realises are listed in the warnings; the method is not applicable only if no row
is. Every designed row is checked by composing it with the plant: R_u, R_d and the 0-fault columns
≤ 1e-9 relative to ‖Q(p)‖‖[G(p); δ]‖ (:func:`fdi_cli.numerics.nullspace.decoupling_error`), the 1-faults
above the sensitivity floor (:func:`fdi_cli.model.internal.relative_transfer`).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult
from fdi_cli.design.common import outputs_and_additive_faults
from fdi_cli.design.isolation.banks import _finish, additive_plant
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import relative_transfer
from fdi_cli.model.options import option_error
from fdi_cli.numerics.defaults import defaults
from fdi_cli.spec.schema import AnyOf, F, List, Map, Num, Poles, Str

#: the 1-faults' relative transfer must exceed this (and strong gains the same, at λ₀)
SENSITIVITY_FLOOR = 1e-6
#: random test points for the visibility rank test of the basis
VISIBILITY_POINTS = 6


def _strong_points(plant, strong):
    """λ₀ values (real time) at which the 1-faults must be seen: DC (s = 0 or z = 1), jω (or e^{jωts})."""
    if strong in (None, "none"):
        return [], []
    freqs = [0.0] if strong == "dc" else [float(w) for w in strong]
    pts = [np.exp(1j * w * plant.ts) if plant.discrete else 1j * w for w in freqs]
    return pts, freqs


def _row_gains(ns, L, E, F, pts):
    """Relative size of the stabilised basis' fault transfer at ``pts``: ‖ρ_f(p)‖ / (‖C̄(p − Ā_L)⁻¹‖
    (‖|T||E| + |K||F|‖ + ‖L‖‖|Y_a||F|‖) + ‖|Y_a||F|‖) per fault column (scale-free: the size of its
    terms before the cancellation that makes a fault in the decoupled span vanish)."""
    G, H = ns.fault_input(E, F)
    Ga, Ha = ns.fault_input_size(E, F)
    Acl = ns.Abar - L @ ns.Cbar
    out = np.zeros((E.shape[1], len(pts)))
    hs = np.linalg.norm(Ha, axis=0)
    for i, p in enumerate(pts):
        if ns.order:
            CR = ns.Cbar @ np.linalg.inv(p * np.eye(ns.order) - Acl)
            R = CR @ (G - L @ H) + H
            den = np.linalg.norm(CR, 2) * (np.linalg.norm(Ga, axis=0) + np.linalg.norm(L, 2) * hs) + hs
        else:
            R, den = H, hs
        out[:, i] = np.linalg.norm(R, axis=0) / np.maximum(den, 1e-300)
    return out


def design_row(plant, zero, one, pts, poles=None, seed: int = 0) -> dict:
    """One structure row: {"system", "order", "degrees", "q", "rank_dec"} or {"infeasible": reason}.
    ``zero``/``one``: fault column indices; ``pts``: strong points λ₀ (real time)."""
    from fdi_cli.numerics.nullspace import check_points, nullspace_basis, stable_basis
    from fdi_cli.numerics.nullspace_rows import least_order_row

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    E = np.hstack([plant.Ed, plant.Ef[:, zero]])
    Fm = np.hstack([plant.Fd, plant.Ff[:, zero]])
    ts = plant.ts if plant.discrete else None
    ns = nullspace_basis(A, B, C, D, E, Fm, ts)
    rank_dec = plant.m - ns.q
    info = {"q": ns.q, "rank_dec": rank_dec, "degrees": list(ns.degrees)}
    if ns.q == 0:
        return {**info, "infeasible": f"rank [G_d G_0] = {rank_dec} = m: no residual is decoupled from d and the "
                                      "0-faults"}
    basis, L, _ = stable_basis(ns)  # for the visibility tests only (the row is realised by least_order_row)
    probe = check_points(A, basis, VISIBILITY_POINTS, seed)
    Ef1, Ff1 = plant.Ef[:, one], plant.Ff[:, one]
    vis = _row_gains(ns, L, Ef1, Ff1, probe).max(axis=1)
    names = [plant.faults[j].name for j in one]
    blind = [nm for nm, g in zip(names, vis) if g <= SENSITIVITY_FLOOR]
    if blind:
        return {**info, "infeasible": f"rank [G_d G_0 G_f] = rank [G_d G_0] = {rank_dec} for f in {blind}: the "
                                      "residual space does not see them"}
    if pts:
        sg = _row_gains(ns, L, Ef1, Ff1, pts)
        weak = [nm for nm, g in zip(names, sg.min(axis=1)) if g <= SENSITIVITY_FLOOR]
        if weak:
            return {**info, "infeasible": f"the residual space's gain to {weak} vanishes at λ₀ = "
                                          f"{[complex(p) for p in pts]} (rank [G_d(λ₀) G_0(λ₀) G_f(λ₀)] = rank "
                                          "[G_d(λ₀) G_0(λ₀)]): not strongly detectable"}
    row = least_order_row(ns, Ef1, Ff1, pts, poles, seed)
    if row is None:
        return {**info, "infeasible": "no basis row combination sees every 1-fault (numerical rank decision)"}
    return {**info, "system": row.system, "order": row.order, "degree_table": row.degree_table, "maximin": row.maximin,
            "fallback": lambda: _basis_combination(ns, seed)}


def _basis_combination(ns, seed):
    """A seeded random combination h ρ_L of the whole stabilised basis (order n_r, decoupled to
    rounding level): used when the least-order row does not verify."""
    from fdi_cli.numerics.nullspace import stable_basis
    from fdi_cli.numerics.statespace import SS

    sysb, _, _ = stable_basis(ns)
    h = np.random.default_rng(seed).standard_normal(ns.q)
    h = h / np.linalg.norm(h)
    return SS(sysb.A, sysb.B, h @ sysb.C, (h @ sysb.D)[None, :], sysb.ts)


def _json_maximin(info: dict) -> dict:
    """The row's maximin record with the probe points as [re, im] pairs (JSON numbers only)."""
    return {k: ([[float(z.real), float(z.imag)] for z in v] if k == "probe_points" else v) for k, v in info.items()}


def _decoupling(plant, g, zero) -> tuple[float, float, float]:
    """R_u, R_d and the worst 0-fault column of g composed with the plant, each relative to
    ‖Q(p)‖‖[G(p); δ]‖ (:func:`fdi_cli.numerics.nullspace.decoupling_error`; a sensor-fault column is
    judged against the generator's size, not against its own cancelled entry)."""
    from fdi_cli.numerics.nullspace import check_points, decoupling_error

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    pts = check_points(A, g)
    ru = decoupling_error(g, A, B, C, D, B, D, True, plant.ku, pts)
    rd = decoupling_error(g, A, B, C, D, plant.Ed, plant.Fd, False, plant.ku, pts)
    r0 = max([decoupling_error(g, A, B, C, D, plant.Ef[:, [c]], plant.Ff[:, [c]], False, plant.ku, pts)
              for c in zero] + [0.0])
    return ru, rd, r0


def design_structure_bank(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.1.2 (residual banks for a signature table), by the nullspace method
    (Varga 2017, Sec. 5.4): one least-order stable residual per row of ``structure``."""
    method = "structure-bank"
    pa = additive_plant(plant)
    kf = len(pa.faults)
    if kf == 0:
        raise MethodNotApplicable(method, "no additive faults declared")
    S = [list(r) for r in opts["structure"]]
    bad = [i + 1 for i, r in enumerate(S) if len(r) != kf or not set(r) <= {0, 1} or 1 not in r]
    if bad:
        raise MethodNotApplicable(method, f"structure rows {bad} must have {kf} entries of 0/1 (one per additive "
                                  f"fault, in spec order {[f.name for f in pa.faults]}) with at least one 1")
    pts, freqs = _strong_points(plant, opts.get("strong", "dc"))
    row_poles = opts.get("row_poles")
    if row_poles is not None and len(row_poles) != len(S):
        raise option_error(opts, "row_poles", f"expected one pole list per structure row ({len(S)})")
    systems, names, groups, rows_done, infeasible, orders = [], [], [], [], {}, []
    table, fallbacks = [], []
    for i, r in enumerate(S):
        zero = [f.column for f, b in zip(pa.faults, r) if b == 0]
        one = [f.column for f, b in zip(pa.faults, r) if b == 1]
        poles = row_poles[i] if row_poles is not None else opts.get("poles")
        try:
            out = design_row(pa, zero, one, pts, poles, int(opts.get("seed", 0)) + i)
        except ValueError as exc:  # pole counts, repeated poles
            raise MethodNotApplicable(method, f"structure row {i + 1}: {exc}") from None
        label = "".join(str(b) for b in r)
        entry = {"row": i + 1, "structure": label, "q": out["q"], "rank_G_d_G_0": out["rank_dec"],
                 "basis_degrees": out["degrees"]}
        if "infeasible" in out:
            infeasible[label] = out["infeasible"]
            entry["infeasible"] = out["infeasible"]
            table.append(entry)
            continue
        g = out["system"]
        ru, rd, r0 = _decoupling(pa, g, zero)
        r1 = min(relative_transfer(pa, g, "f", [c]) for c in one)
        entry.update({"order": out["order"], "least_order": out["order"], "least_order_reached": True,
                      "order_search": out["degree_table"], "maximin": _json_maximin(out["maximin"])})
        if max(ru, rd, r0) > defaults["exact_decoupling_rtol"]:  # the least-order polynomial row lost digits: whole basis
            entry["least_order_row_residuals"] = [ru, rd, r0]
            g = out["fallback"]()
            ru, rd, r0 = _decoupling(pa, g, zero)
            r1 = min(relative_transfer(pa, g, "f", [c]) for c in one)
            entry.update({"order": g.n, "least_order_reached": False})
            infeasible_note = (f"structure row {''.join(map(str, r))}: the least-order residual (order "
                               f"{out['order']}) does not verify to {defaults['exact_decoupling_rtol']:g}; a combination of the "
                               f"whole basis (order {g.n}) is used")
            fallbacks.append(infeasible_note)
        entry.update({"Ru_relative": ru, "Rd_relative": rd, "R0_relative_max": r0, "R1_relative_min": r1})
        table.append(entry)
        if max(ru, rd, r0) > defaults["exact_decoupling_rtol"] or r1 <= SENSITIVITY_FLOOR:
            infeasible[label] = (f"the designed residual does not verify (R_u {ru:.1e}, R_d {rd:.1e}, 0-faults "
                                 f"{r0:.1e}, 1-faults {r1:.1e})")
            continue
        groups.append((len(systems),))
        systems.append(g)
        names.append(f"r{i + 1}")
        rows_done.append(label)
        orders.append(g.n)
    if not systems:
        raise MethodNotApplicable(method, "no row of the structure can be realised: "
                                  + "; ".join(f"{k}: {v}" for k, v in infeasible.items()), ["fault-subsets"])
    warnings = [f"structure row {k} not realised: {v}" for k, v in infeasible.items()] + fallbacks
    checks = {"scheme": "structure matrix", "rows": table, "realised_rows": rows_done, "orders": orders,
              "strong_frequencies": freqs, "decoupling_rtol": defaults["exact_decoupling_rtol"]}
    notes = [f"{len(systems)} of {len(S)} structure rows realised, orders {orders} (least order per row: the "
             "smallest basis degree at which every 1-fault is seen, unless a warning says otherwise)"]
    # the decoupling was verified above (in the ‖Q‖‖G‖ measure); _finish measures the signatures
    return _finish(plant, pa, systems, groups, names, method, opts, {}, checks, notes, warnings)


STRUCTURE_OPTIONS = Map({
    "structure": F(List(List(Num(integer=True, minimum=0, maximum=1)),
                        doc="rows of 0/1, one entry per additive fault in spec order: 1 = the residual must see "
                            "the fault, 0 = it must be insensitive to it"), required=True),
    "strong": F(AnyOf(Str(enum=["dc", "none"]), List(Num(minimum=0)),
                      expected="'dc', 'none' or a list of frequencies [rad/s]",
                      doc="where the 1-faults must be seen strongly (nonzero gain): dc, none, or frequencies"),
                default="dc"),
    "poles": F(Poles("poles for every row (at least as many as a row's order, distinct; a row of order k uses "
                     "the first k); default: the stable mirror of the basis modes, spread over their magnitudes")),
    "row_poles": F(List(Poles(), doc="one pole list per structure row (overrides poles)")),
    "seed": F(Num(integer=True, minimum=0, doc="seed of the probe points of the row choice (visibility, maximin)"), default=0),
}, exclusive=[("poles", "row_poles")])


METHODS = [
    Method("structure-bank", "Ding 2008, Sec. 13.1.2 (structure matrix / signature table)",
           "bank of least-order residuals for a given structure matrix (one per row: decoupled from d and the "
           "0-faults, sensitive to the 1-faults), by the nullspace method", STRUCTURE_OPTIONS,
           "per row: rank[G_d G_0] < m and rank[G_d G_0 G_f] > rank[G_d G_0] for every 1-fault f (pointwise at "
           "λ₀ for strong detection)", outputs_and_additive_faults, design_structure_bank),
]
