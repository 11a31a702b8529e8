"""Fault-free Monte Carlo on sampled uncertain plants (FAR under model uncertainty).

The residual generator is designed for the nominal plant; the installation runs on a plant of the declared
uncertainty set — norm-bounded (Ding 2008, (8.12)–(8.13)), polytopic ((8.5)/(8.35)) or a parametric box
(affine parameters, e.g. (3.79)). The norm-based thresholds of Secs. 9.4–9.7 (Algs 9.1–9.6, ``norm-lmi``)
promise a bound on the fault-free evaluation for *every* admissible uncertainty and disturbance; this module
samples the uncertainty so that the promise (FAR = 0) can be assessed.

:func:`sampled_plant_runs` draws ``count`` constant plants with the uncertainty's own sampler
(:meth:`~fdi_cli.model.uncertainty.Polytopic.sample`: the vertices first, then Dirichlet(1) points;
:meth:`~fdi_cli.model.uncertainty.NormBounded.sample`: Δ uniform in the bound plus boundary points;
:class:`~fdi_cli.model.uncertainty.ParametricBox`: its 2^p box corners, then interior points), splits the
``setup.runs`` runs into ``count`` groups, and simulates each group vectorised on its plant with the
machinery of :mod:`fdi_cli.simulate.montecarlo` (same exogenous-signal model, same assembly with the
nominal generator and controller). Stochastic uncertainty (time-varying p_i(k), Sec. 8.5) is not a constant
plant: use :func:`fdi_cli.analysis.robust.stochastic_monte_carlo` instead.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.simulate.montecarlo import Runs, SimulationSetup, _exogenous, _run, _x0

_KINDS = ("norm_bounded", "polytopic", "parametric")


def _group_sizes(runs: int, count: int) -> list[int]:
    base, extra = divmod(runs, count)
    return [base + (1 if g < extra else 0) for g in range(count)]


def sampled_plant_runs(setup: SimulationSetup, unc, count: int, stream: int) -> Runs:
    """Fault-free runs of the installation on ``count`` plants sampled from ``unc``.

    Parameters
    ----------
    setup : the pipeline's :class:`~fdi_cli.simulate.montecarlo.SimulationSetup` (nominal plant, controller,
        generator, simulation section, ``runs`` = the total number of runs, ``seed``).
    unc : a NormBounded, Polytopic or ParametricBox uncertainty of ``setup.plant`` (``plant.meta["uncertainty"]``,
        ``spec.uncertainty``; a raw spec dict is converted with :func:`~fdi_cli.model.uncertainty.from_spec`).
    count : number of sampled plants (run groups), 1 ≤ count ≤ setup.runs; group g gets ``runs // count``
        runs (the first ``runs % count`` groups one more).
    stream : random stream (independent of :func:`~fdi_cli.simulate.montecarlo.fault_free_runs`'s stream when
        different); the plants come from ``default_rng([seed, stream, 0])``, the signals of group g from
        ``default_rng([seed, stream, 1, g])``.

    Returns
    -------
    Runs with ``r`` (runs, N, nr) over all groups, ``y0``/``u0`` of the first run of group 0, and ``extra``:
    ``group`` (runs,) the plant index of each run, ``plants`` the sampled plants, ``r_known_input``
    (count, N, nr) the known-input response of r on each plant (nonzero under uncertainty: R_u ≠ 0).
    """
    from fdi_cli.model.uncertainty import from_spec
    from fdi_cli.simulate.assembly import assemble

    if unc is None:
        raise NumericsError("sampled_plant_runs: no uncertainty given (plant.meta['uncertainty'] is empty)")
    unc = from_spec(unc, setup.plant)  # a typed object passes through; a raw spec dict is converted
    kind = getattr(unc, "kind", None)
    if kind not in _KINDS:
        raise NumericsError(f"sampled_plant_runs: uncertainty kind {kind!r} is not a set of constant plants "
                            f"(expected one of {', '.join(_KINDS)}; stochastic: analysis.robust.stochastic_monte_carlo)")
    runs = int(setup.runs)
    count = int(count)
    if not 1 <= count <= runs:
        raise NumericsError(f"sampled_plant_runs: count = {count} plants needs 1 ≤ count ≤ runs = {runs}")
    plants = list(unc.sample(setup.plant, count, np.random.default_rng([setup.seed, stream, 0])))[:count]
    t = setup.t
    rs, groups, known = [], [], []
    y0 = u0 = None
    for g, (pv, size) in enumerate(zip(plants, _group_sizes(runs, count))):
        asm = assemble(pv, setup.controller, setup.generator)
        exo = _exogenous(setup, asm, size, np.random.default_rng([setup.seed, stream, 1, g]))
        res = _run(asm.system, exo, _x0(setup, asm), asm, t)
        rs.append(res.r)
        groups.append(np.full(size, g))
        known.append(res.extra["r_known_input"])
        if g == 0:
            y0, u0 = res.y0, res.u0
    return Runs(t, np.concatenate(rs, axis=0), y0, u0,
                {"group": np.concatenate(groups), "plants": plants, "r_known_input": np.stack(known),
                 "uncertainty": kind})


__all__ = ["sampled_plant_runs"]
