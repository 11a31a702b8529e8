"""The internal form of a residual generator: its composition with the plant.

For the plant  x' = A x + B u + E_d d + E_f f + B_w w,  y = C x + D u + F_d d + F_f f + v  and the
generator  z' = A_g z + B_gu u + B_gy y,  r = C_g z + D_gu u + D_gy y, the composed system maps
[u; d; f; w; v] to r. Its u-block R_u must vanish (the generator decouples the known input);
R_d and R_f are what robustness and sensitivity indices are computed from.

A generator in observer form (a state map T with z − T x free of the plant state: T A − A_g T = B_gy C and
C_g T + D_gy C = 0, the Luenberger conditions of Ding 2008, Thm 5.7 / eq. (5.71)–(5.73)) has, in the
coordinates (x, e = z − T x), a composition whose plant states are exactly unobservable from r: the fault
channel is e' = A_g e + (B_gy F_f − T E_f) f, r = C_g e + D_gy F_f f, of the generator's order.
:func:`internal_form` uses that realisation for R_f (norms, gains, sweeps) once its frequency response agrees
with the full composition at random points (``defaults["reduction_rtol"]``); every relative transfer (the
decoupling and sensitivity verdicts) is still read on the full composition, or, from PRODUCT_FORM_ORDER composed
states on, as the product of the plant's and the generator's responses that the block-triangular composition
equals (:func:`relative_transfer`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, eigenvalues, shared_freqresp


@dataclass(frozen=True)
class InternalForm:
    system: SS  # [u, d, f, w, v] -> r
    slices: dict  # channel group -> slice of the inputs
    faults: SS | None = None  # f -> r in error coordinates (observer-form generators), verified; else None

    def block(self, name: str) -> SS:
        if name == "f" and self.faults is not None:
            return self.faults
        return self.system.columns(self.slices[name])

    def fault(self, plant, name: str) -> SS:
        """r's transfer from one additive fault."""
        f = plant.fault(name)
        if self.faults is not None:
            return self.faults.columns(slice(f.column, f.column + 1))
        start = self.slices["f"].start
        return self.system.columns(slice(start + f.column, start + f.column + 1))


def plant_in_domain(plant, generator_system: SS):
    """The plant in the generator's time domain (ZOH-discretised for sampled generators)."""
    return plant.in_domain(generator_system.domain)


def internal_form(plant, generator_system: SS, state_map: np.ndarray | None = None) -> InternalForm:
    """The generator composed with the plant, [u, d, f, w, v] → r.

    Parameters
    ----------
    plant : Plant
    generator_system : SS
        The generator [u; y] → r.
    state_map : ndarray, optional
        T (n_g × n) of an observer-form generator (module docstring): R_f is then realised in error
        coordinates, of the generator's order, when that realisation verifies (:func:`error_coordinates`).

    Returns
    -------
    InternalForm
    """
    p = plant_in_domain(plant, generator_system)
    g = generator_system
    ku, m = p.ku, p.m
    Bgu, Bgy = g.B[:, :ku], g.B[:, ku:]
    Dgu, Dgy = g.D[:, :ku], g.D[:, ku:]
    n, ng = p.n, g.n
    Bw = p.Bw if p.Bw is not None else np.zeros((n, 0))
    q = Bw.shape[1]
    A = np.block([[p.A, np.zeros((n, ng))], [Bgy @ p.C, g.A]])
    B = np.block([
        [p.B, p.Ed, p.Ef, Bw, np.zeros((n, m))],
        [Bgu + Bgy @ p.D, Bgy @ p.Fd, Bgy @ p.Ff, np.zeros((ng, q)), Bgy],
    ])
    C = np.hstack([Dgy @ p.C, g.C])
    D = np.hstack([Dgu + Dgy @ p.D, Dgy @ p.Fd, Dgy @ p.Ff, np.zeros((g.n_outputs, q)), Dgy])
    sizes = {"u": ku, "d": p.kd, "f": p.kf, "w": q, "v": m}
    slices, col = {}, 0
    for key, k in sizes.items():
        slices[key] = slice(col, col + k)
        col += k
    faults = error_coordinates(p, g, state_map) if state_map is not None and p.kf else None
    return InternalForm(SS(A, B, C, D, g.ts), slices, faults)


#: composed order (n + n_g) from which :func:`relative_transfer` reads R(p) as a product of the plant's and the
#: generator's responses instead of a solve on the composition (:func:`_product_form`)
PRODUCT_FORM_ORDER = 60


def _product_form(p, g: SS, block: str, cols: list, pts: np.ndarray) -> tuple:
    """R(p), the cancellation-free size |R_y(p)| |G(p)| (+ |R_u(p)| for the u block), G(p) and R_y(p) of the
    channel ``block``/``cols`` → r, from the generator's and the plant's own frequency responses.

    The composition is block triangular (A = [A, 0; B_gy C, A_g], module docstring), so its transfer from the
    channel is exactly R_y(p) G(p) + R_direct(p), with R_direct = R_u of the generator for the u block and 0
    else; evaluated as that product, each point costs two solves of the orders n and n_g instead of one of
    n + n_g, and the two responses (all channels of the plant, all inputs of the generator) are computed once
    for every relative transfer of the generator (:func:`~fdi_cli.numerics.statespace.shared_freqresp`). The
    rounding of the product is of the order of eps times the denominator, as that of the solve on the
    composition: a decoupled channel still reads ≈ 1e-15.

    Parameters
    ----------
    p : Plant
        The plant in the generator's time domain.
    g : SS
        The generator [u; y] → r.
    block : str
        ``u``, ``d`` or ``f``.
    cols : list of int
        Columns of the block.
    pts : ndarray
        Complex test points.

    Returns
    -------
    tuple of ndarray (P, ·, ·)
        (R, denominator, G, R_y).
    """
    plant_all = SS(p.A, np.hstack([p.B, p.Ed, p.Ef]), p.C, np.hstack([p.D, p.Fd, p.Ff]), g.ts)
    start = {"u": 0, "d": p.ku, "f": p.ku + p.kd}[block]
    G = shared_freqresp(plant_all, pts)[:, :, [start + c for c in cols]]
    Rg = shared_freqresp(g, pts)
    Ry = Rg[:, :, p.ku:p.ku + p.m]
    R, den = Ry @ G, np.abs(Ry) @ np.abs(G)
    if block == "u":
        R, den = R + Rg[:, :, cols], den + np.abs(Rg[:, :, cols])
    return R, den, G, Ry


def transfer_at(plant, generator_system: SS, block: str, cols: list, points: np.ndarray) -> np.ndarray:
    """R(p), the transfer of the channel ``block``/``cols`` to r at complex points, read as
    :func:`relative_transfer` reads it: on the composition (:func:`internal_form`) below PRODUCT_FORM_ORDER
    composed states, else as the product of the plant's and the generator's responses (:func:`_product_form`).

    Parameters
    ----------
    plant : Plant
    generator_system : SS
        The generator [u; y] → r.
    block : str
        ``u``, ``d`` or ``f``.
    cols : list of int
        Columns of the block.
    points : ndarray
        Complex points (s, or z for a discrete generator).

    Returns
    -------
    ndarray
        Shape (len(points), n_r, len(cols)).
    """
    p = plant_in_domain(plant, generator_system)
    if p.n + generator_system.n >= PRODUCT_FORM_ORDER:
        return _product_form(p, generator_system, block, list(cols), points)[0]
    form = internal_form(plant, generator_system)
    start = form.slices[block].start
    return form.system.columns([start + c for c in cols]).freqresp(points)


def _test_points(plant, generator_system: SS, npoints: int, seed: int) -> np.ndarray:
    """Random complex points at the time scale of plant and generator (discrete: near the unit circle)."""
    rng = np.random.default_rng(seed)
    if generator_system.discrete:
        return np.exp(1j * rng.uniform(0.05, np.pi - 0.05, npoints)) * rng.uniform(0.8, 1.2, npoints)
    mags = np.abs(np.concatenate([eigenvalues(plant.A), generator_system.poles(), [1.0]]))
    scale = np.median(mags[mags > 0]) if np.any(mags > 0) else 1.0
    return scale * rng.uniform(0.1, 10, npoints) * np.exp(1j * rng.uniform(0.1, np.pi / 2, npoints))


def error_coordinates(p, g: SS, T: np.ndarray, npoints: int = 4, seed: int = 1) -> SS | None:
    """The fault channel f → r of an observer-form generator in error coordinates e = z − T x (module
    docstring): SS(A_g, B_gy F_f − T E_f, C_g, D_gy F_f), order n_g instead of n + n_g.

    Accepted only when its frequency response agrees with the full composition R_y(p) G_f(p) at ``npoints``
    random points to ``defaults["reduction_rtol"]``, relative to the uncancelled size ‖|R_y(p)| |G_f(p)|‖_F
    (as :func:`relative_transfer`): the reduction is exact when T satisfies the Luenberger conditions, and the
    check rejects a state map that does not (for instance one left behind by a later change of the
    generator's realisation).

    Parameters
    ----------
    p : Plant
        The plant in the generator's time domain.
    g : SS
        The generator [u; y] → r.
    T : ndarray
        The state map, n_g × n.

    Returns
    -------
    SS or None
        The verified channel [f] → r, or None (the state map does not verify, or has the wrong shape).
    """
    T = np.asarray(T, float)
    if T.shape != (g.n, p.n):
        return None
    Bgy, Dgy = g.B[:, p.ku:], g.D[:, p.ku:]
    red = SS(g.A, Bgy @ p.Ff - T @ p.Ef, g.C, Dgy @ p.Ff, g.ts)
    pts = _test_points(p, g, npoints, seed)
    Ry = g.columns(slice(p.ku, p.ku + p.m)).freqresp(pts)
    Gf = SS(p.A, p.Ef, p.C, p.Ff, g.ts).freqresp(pts)
    R = red.freqresp(pts)
    for i in range(len(pts)):
        size = np.linalg.norm(np.abs(Ry[i]) @ np.abs(Gf[i]))
        if not np.linalg.norm(R[i] - Ry[i] @ Gf[i]) <= defaults["reduction_rtol"] * size:
            return None
    return red


def relative_transfer(plant, generator_system: SS, block: str = "u", cols=None, npoints: int = 8,
                      seed: int = 0) -> float:
    """Scale-free size of the transfer from inputs ``block`` (``u``, ``d`` or ``f``; ``cols``
    selects columns) to r: max over random test points p of

        ‖R(p)‖_F / max(‖ |R_y(p)| |G_y·(p)| + |R_·,direct(p)| ‖_F, ε ‖R_y(p)‖_F ‖G_y·(p)‖_F),  ε = transfer_floor_rtol

    R = R_y G_y· + R_direct is a sum of products; the denominator is the size those terms would
    have without any cancellation. The value is ≈ 1e-15 when the transfer vanishes by exact
    cancellation (decoupling) and O(1) when it does not, whatever the units of the channels.

    R(p) is read on the full composition (:func:`internal_form`) below PRODUCT_FORM_ORDER composed states, and
    from there on as the product R_y(p) G_y·(p) + R_direct(p) of the generator's and the plant's own responses
    (:func:`_product_form`).
    """
    p = plant_in_domain(plant, generator_system)
    E, F = {"u": (p.B, p.D), "d": (p.Ed, p.Fd), "f": (p.Ef, p.Ff)}[block]
    local = list(range(E.shape[1])) if cols is None else list(cols)
    if not local:
        return 0.0
    pts = _test_points(p, generator_system, npoints, seed)
    if p.n + generator_system.n >= PRODUCT_FORM_ORDER:
        R, den, G, Ry = _product_form(p, generator_system, block, local, pts)
    else:
        form = internal_form(plant, generator_system)
        blk = form.slices[block]
        R = form.system.columns([blk.start + c for c in local]).freqresp(pts)
        G = SS(p.A, E[:, local], p.C, F[:, local], generator_system.ts).freqresp(pts)
        Ry = generator_system.columns(slice(p.ku, p.ku + p.m)).freqresp(pts)
        den = np.abs(Ry) @ np.abs(G)
        if block == "u":
            den = den + np.abs(generator_system.columns(local).freqresp(pts))
    # a channel that reaches only outputs the residual ignores has den ≈ 0 too: floor it at the scale
    # of the generator and the channel (transfer_floor_rtol ‖R_y‖ ‖G‖) so that rounding noise over rounding
    # noise does not read as a transfer
    floor = [defaults["transfer_floor_rtol"] * np.linalg.norm(Ry[i]) * np.linalg.norm(G[i]) for i in range(len(pts))]
    rel = [np.linalg.norm(R[i]) / max(np.linalg.norm(den[i]), floor[i], 1e-300) for i in range(len(pts))]
    return float(max(rel))
