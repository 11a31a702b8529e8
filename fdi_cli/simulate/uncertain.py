"""Monte Carlo on sampled uncertain plants (FAR and FDR under model uncertainty).

The residual generator is designed for the nominal plant; the installation runs on a plant of the declared
uncertainty set — norm-bounded (Ding 2008, (8.12)–(8.13)), polytopic ((8.5)/(8.35)) or a parametric box
(affine parameters, e.g. (3.79)). The norm-based thresholds of Secs. 9.4–9.7 (Algs 9.1–9.6, ``norm-lmi``)
promise a bound on the fault-free evaluation for *every* admissible uncertainty and disturbance; this module
samples the uncertainty so that the promise (FAR = 0) can be assessed.

:func:`sampled_plant_runs` draws ``count`` constant plants with the uncertainty's own sampler
(:meth:`~fdi_cli.model.uncertainty.Polytopic.sample`: the vertices first, then Dirichlet(1) points;
:meth:`~fdi_cli.model.uncertainty.NormBounded.sample`: Δ uniform in the bound plus boundary points;
:class:`~fdi_cli.model.uncertainty.ParametricBox`: its 2^p box corners, then interior points), splits the
``setup.runs`` runs into ``count`` groups, and simulates each group on its plant with the
machinery of :mod:`fdi_cli.simulate.montecarlo` (same exogenous-signal model, same assembly with the
nominal generator and controller). With ``scenarios`` the fault scenarios are simulated on the same plants and
runs (common random numbers, as :func:`~fdi_cli.simulate.montecarlo.scenario_runs`: one deterministic fault
response per plant for additive faults, switched systems for multiplicative ones). Every plant and run advances
in one time recursion (:func:`_batch_simulate`, batched matmul over the plants). Stochastic uncertainty
(time-varying p_i(k), Sec. 8.5) is not a constant plant: use :func:`fdi_cli.analysis.robust_generators.stochastic_monte_carlo`
instead.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.simulate.lti import ROW_ALIGN, simulate
from fdi_cli.simulate.montecarlo import Runs, SimulationSetup, _exogenous, _x0
from fdi_cli.simulate.signals import fault_signal

_KINDS = ("norm_bounded", "polytopic", "parametric", "multimodel")


def _group_sizes(runs: int, count: int, weights=None) -> list[int]:
    """Runs per plant: equal shares (the first ``runs % count`` one more), or, with a model set's declared
    probabilities ``weights``, shares in proportion to them (largest remainders), so that the pooled runs sample the
    declared distribution (Ding 2008, Sec. 11.3: the FAR over the uncertainty as a probability)."""
    if weights is None:
        base, extra = divmod(runs, count)
        return [base + (1 if g < extra else 0) for g in range(count)]
    w = np.asarray(weights[:count], float)
    exact = runs * w / w.sum()
    sizes = np.floor(exact).astype(int)
    sizes[np.argsort(sizes - exact, kind="stable")[:runs - int(sizes.sum())]] += 1
    return [int(x) for x in sizes]


def sampled_plant_runs(setup: SimulationSetup, unc, count: int, stream: int, scenarios=(),
                       groups: tuple[int, int] | None = None) -> Runs:
    """Fault-free (and, with ``scenarios``, faulty) runs of the installation on ``count`` plants sampled from ``unc``.

    Parameters
    ----------
    setup : the pipeline's :class:`~fdi_cli.simulate.montecarlo.SimulationSetup` (nominal plant, controller,
        generator, simulation section, ``runs`` = the total number of runs, ``seed``).
    unc : a NormBounded, Polytopic or ParametricBox uncertainty of ``setup.plant`` (``plant.meta["uncertainty"]``,
        ``spec.uncertainty``; a raw spec dict is converted with :func:`~fdi_cli.model.uncertainty.from_spec`).
    count : number of sampled plants (run groups), 1 ≤ count ≤ setup.runs; group g gets ``runs // count``
        runs (the first ``runs % count`` groups one more). A multimodel uncertainty gives at most its models, and
        with declared weights each model runs in proportion to its weight (:func:`_group_sizes`).
    stream : random stream (independent of :func:`~fdi_cli.simulate.montecarlo.fault_free_runs`'s stream when
        different); the plants come from ``default_rng([seed, stream, 0])``, the signals of group g from
        ``default_rng([seed, stream, 1, g])``.
    scenarios : validated spec fault scenarios (``simulation.scenarios``); each is simulated on every sampled plant
        with the same exogenous signals as the fault-free runs of its group.
    groups : (g0, g1): simulate only the run groups g0 … g1 − 1 (all ``count`` plants are sampled, so a group's
        plant and signals are those of the whole call: a chunk of :mod:`fdi_cli.simulate.chunked`).

    Returns
    -------
    Runs with ``r`` (runs, N, nr) over all groups, ``y0``/``u0`` of the first run of group 0, and ``extra``:
    ``group`` (runs,) the plant index of each run, ``plants`` the sampled plants, ``r_known_input``
    (count, N, nr) the known-input response of r on each plant (nonzero under uncertainty: R_u ≠ 0),
    ``scenario_r`` {scenario name: (runs, N, nr)} the residuals of the same runs under each scenario.
    """
    from fdi_cli.model.uncertainty import from_spec
    from fdi_cli.simulate.assembly import assemble

    if unc is None:
        raise NumericsError("sampled_plant_runs: no uncertainty given (plant.meta['uncertainty'] is empty)")
    unc = from_spec(unc, setup.plant)  # a typed object passes through; a raw spec dict is converted
    kind = getattr(unc, "kind", None)
    if kind not in _KINDS:
        raise NumericsError(f"sampled_plant_runs: uncertainty kind {kind!r} is not a set of constant plants "
                            f"(expected one of {', '.join(_KINDS)}; stochastic: analysis.robust_generators.stochastic_monte_carlo)")
    runs = int(setup.runs)
    count = int(count)
    if not 1 <= count <= runs:
        raise NumericsError(f"sampled_plant_runs: count = {count} plants needs 1 ≤ count ≤ runs = {runs}")
    plants = list(unc.sample(setup.plant, count, np.random.default_rng([setup.seed, stream, 0])))[:count]
    count = len(plants)  # a model set (multimodel) enumerates its models: fewer groups when it has fewer
    g0, g1 = groups or (0, count)
    t = setup.t
    sizes = _group_sizes(runs, count, getattr(unc, "weights", None) if kind == "multimodel" else None)[g0:g1]
    plants = plants[g0:g1]
    count = g1 - g0
    asms = [assemble(pv, setup.controller, setup.generator) for pv in plants]
    asm = asms[0]  # every plant shares the structure (input/output slices) of the installation
    exos = [_exogenous(setup, a, size, np.random.default_rng([setup.seed, stream, 1, g0 + g]))
            for g, (a, size) in enumerate(zip(asms, sizes))]
    systems = _common_order([a.system for a in asms])
    x0 = np.r_[_x0(setup, asm), np.zeros(systems[0].n - asm.system.n)]
    r, known = _batch_run([(0, systems)], exos, x0, asm)
    ro, yo, uo = asm.outputs["r"], asm.outputs["y"], asm.outputs["u"]
    # y, u of the first run of group 0 (plots), as montecarlo._run
    first = simulate(systems[0].columns(exos[0].random_cols), exos[0].random[:1])[0]
    out_c = simulate(systems[0].columns(exos[0].common_cols), exos[0].common, x0)[0]
    faulty = {}
    for sc in scenarios:
        fault = setup.plant.fault(sc["fault"])
        fsig = fault_signal(sc, t)
        if fault.additive:  # superposition: one deterministic fault response per plant
            col = [asm.inputs["f"].start + fault.column]
            Uf = np.broadcast_to(fsig[None, None, :, None], (count, 1, t.size, 1))
            rf = _batch_simulate([(0, [s.rows(list(range(ro.start, ro.stop))).columns(col) for s in systems])], Uf)
            faulty[sc["name"]] = _ungroup(r + rf, sizes)
        else:  # parameter change: switched systems, same switch instants on every plant
            values = np.round(fsig, 12)
            change = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
            cache = {0.0: systems}  # theta = 0: the fault-free installations (A + 0·A_i = A), not assembled again
            for k in change:
                th = float(values[k])
                if th not in cache:
                    cache[th] = _common_order([assemble(pv.with_faults({fault.name: th}), setup.controller,
                                                        setup.generator).system for pv in plants])
            faulty[sc["name"]] = _ungroup(_batch_run([(int(k), cache[float(values[k])]) for k in change], exos, x0,
                                                     asm)[0], sizes)
    return Runs(t, _ungroup(r, sizes), out_c[:, yo] + first[:, yo], out_c[:, uo] + first[:, uo],
                {"group": np.repeat(np.arange(g0, g1), sizes), "plants": plants, "r_known_input": known,
                 "uncertainty": kind, "scenario_r": faulty, "unstable": unstable_installations(asms, t.size)})


def unstable_installations(asms, samples: int) -> dict:
    """Which sampled installations (plant, controller and generator) grow without bound over the run: ``plants``
    the indices of those whose fastest mode grows by more than ``growth_limit`` (numerics defaults) over the
    ``samples`` of a run, ``growth`` the largest such factor (max over the plants of ρ^(samples−1), ρ the
    spectral radius of the sampled installation, a discrete system; 1 for a marginal or stable one). Their
    alarms measure the instability, not the residual generator."""
    from fdi_cli.numerics.defaults import defaults

    rho = [float(np.max(np.abs(np.linalg.eigvals(a.system.A)), initial=0.0)) for a in asms]
    with np.errstate(over="ignore"):
        growth = [r ** max(samples - 1, 0) if r > 1.0 else 1.0 for r in rho]
    return {"plants": [g for g, k in enumerate(growth) if k > defaults["growth_limit"]],
            "growth": max(growth, default=1.0)}


def simulate_systems(systems: list, U: np.ndarray) -> np.ndarray:
    """Outputs (G, N, ny) of G discrete systems with equal input and output counts (e.g. one installation per
    sampled plant, of any state orders) for one common input sequence.

    Parameters
    ----------
    systems : list of SS
        Discrete systems; orders may differ (padded by :func:`_common_order`, exact).
    U : ndarray (N, nu)
        The input held over each sample, the same for every system.

    Returns
    -------
    ndarray (G, N, ny)
        The outputs, from one batched time recursion over all systems (:func:`_batch_simulate`), equal to
        :func:`~fdi_cli.simulate.lti.simulate` of each system to rounding.
    """
    U = np.asarray(U, dtype=float)
    padded = _common_order(list(systems))
    return _batch_simulate([(0, padded)], np.broadcast_to(U, (len(padded), 1) + U.shape))[:, 0]


def _common_order(systems: list) -> list:
    """The discrete installations of models of different state dimensions (multimodel uncertainty) padded to one
    order with states that nothing drives and nothing reads (A = 0, B = 0, C = 0: exact), so that one batched
    recursion advances them all."""
    from fdi_cli.numerics.statespace import SS

    n = max(s.n for s in systems)
    out = []
    for s in systems:
        k = n - s.n
        out.append(s if k == 0 else SS(np.block([[s.A, np.zeros((s.n, k))], [np.zeros((k, n))]]),
                                       np.vstack([s.B, np.zeros((k, s.B.shape[1]))]),
                                       np.hstack([s.C, np.zeros((s.C.shape[0], k))]), s.D, s.ts))
    return out


def _ungroup(R: np.ndarray, sizes) -> np.ndarray:
    """(G, R_max, N, k) padded groups -> (Σ sizes, N, k)."""
    return np.concatenate([R[g, :size] for g, size in enumerate(sizes)], axis=0)


def _batch_run(segments, exos, x0, asm) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (G, R_max, N, nr) of every group (padded with zero-input runs) and the known-input response
    (G, N, nr): the decomposition of :func:`~fdi_cli.simulate.montecarlo._run` (known input once per plant,
    random inputs per run), with every plant in one recursion."""
    ro = asm.outputs["r"]
    r_idx = list(range(ro.start, ro.stop))
    e0 = exos[0]
    Rmax = max(e.random.shape[0] for e in exos)
    Rmax += -Rmax % ROW_ALIGN  # a run's bits do not depend on the group sizes (lti.ROW_ALIGN)
    Ur = np.zeros((len(exos), Rmax) + e0.random.shape[1:])
    for g, e in enumerate(exos):
        Ur[g, :e.random.shape[0]] = e.random
    Uc = np.stack([e.common for e in exos])[:, None]
    known = _batch_simulate([(k, [s.rows(r_idx).columns(e0.common_cols) for s in ss]) for k, ss in segments],
                            Uc, x0)[:, 0]
    rand = _batch_simulate([(k, [s.rows(r_idx).columns(e0.random_cols) for s in ss]) for k, ss in segments], Ur)
    return known[:, None] + rand, known


def _batch_simulate(segments, U: np.ndarray, x0=None) -> np.ndarray:
    """Outputs (G, R, N, ny) of G discrete systems of equal size for inputs U (G, R, N, nu): one time recursion
    advances every plant and run at once (batched matmul; the recursion of
    :func:`~fdi_cli.simulate.lti._simulate_block` with a leading plant axis). ``segments`` = [(k_start, [sys_g]),
    ...] sorted from 0, the state carried over at each switch (as :func:`~fdi_cli.simulate.lti.simulate_segments`);
    ``x0`` (n,) or None."""
    G, R, N, _ = U.shape
    n, ny = segments[0][1][0].n, segments[0][1][0].n_outputs
    Y = np.empty((G, R, N, ny))
    z = np.zeros((G, R, n + ny))
    if x0 is not None:
        z[..., :n] = x0
    znew, tmp = np.empty_like(z), np.empty_like(z)
    bounds = [k for k, _ in segments[1:]] + [N]
    for (k0, systems), k1 in zip(segments, bounds):
        W = np.zeros((G, n + ny, n + ny))
        W[:, :n] = np.stack([np.vstack([s.A, s.C]).T for s in systems])
        V = np.stack([np.vstack([s.B, s.D]).T for s in systems])
        for k in range(k0, k1):
            np.matmul(z, W, out=znew)
            np.matmul(U[:, :, k], V, out=tmp)
            znew += tmp
            Y[:, :, k] = znew[..., n:]
            z, znew = znew, z
    return Y



def plant_counts(alarm: np.ndarray, group: np.ndarray, count: int, t=None, start=None) -> tuple[np.ndarray, np.ndarray]:
    """Per sampled plant, the runs counted and those alarming, by one bincount over the runs (``group``: the plant
    index of each run, as ``Runs.extra["group"]`` of :func:`sampled_plant_runs`).

    ``start`` None: fault-free runs, (runs of each plant, its runs with any alarm). ``start`` (the onset [s], ``t``
    the time grid): one fault scenario by the rule of :func:`~fdi_cli.simulate.montecarlo.detection_statistics`
    (runs of the plant whose alarm was off at the onset, those of them alarming at or after it). Counts of disjoint
    sets of runs add (the chunks of :mod:`fdi_cli.simulate.chunked`)."""
    alarm = np.asarray(alarm, bool)
    if start is None:
        counted, hit = np.ones(alarm.shape[0], bool), alarm.any(axis=1)
    else:
        k0 = int(np.searchsorted(t, start - 1e-12))
        counted = ~alarm[:, k0 - 1] if k0 else np.ones(alarm.shape[0], bool)
        hit = counted & alarm[:, k0:].any(axis=1)
    return np.bincount(group[counted], minlength=count), np.bincount(group[hit], minlength=count)


def per_plant_rates(alarm: np.ndarray, group: np.ndarray, count: int, t=None, start=None) -> np.ndarray:
    """The alarm rate of each sampled plant from :func:`plant_counts` (same arguments): the FAR of fault-free runs
    (``start`` None) or the FDR of one fault scenario (:func:`count_rates`)."""
    return count_rates(*plant_counts(alarm, group, count, t, start), np.bincount(group, minlength=count))


def count_rates(counted, hit, runs) -> np.ndarray:
    """Rates hit / counted per plant from :func:`plant_counts` and the runs of each plant: NaN for a plant without
    runs; 0 for a plant whose runs were all in alarm at the onset (no run detected the fault, the FDR of
    :func:`~fdi_cli.simulate.montecarlo.detection_statistics`)."""
    n, h, total = (np.asarray(x) for x in (counted, hit, runs))
    return np.where(n > 0, h / np.maximum(n, 1), np.where(total > 0, 0.0, np.nan))


def verdict_over_plants(counted, detected, far_runs: int, far_alarm_runs: int, far_per_plant, sensitive: bool = True,
                        level: float | None = None) -> dict:
    """The verdict on one fault scenario over the sampled plants: the detection verdict's test on each plant.

    Plant j is *detected* when its runs that were off at the onset alarm significantly more often than the
    fault-free runs over all sampled plants (the one-sided Fisher exact test of
    :func:`~fdi_cli.simulate.montecarlo.detection_verdict` at ``level``: plant j's counted and detecting runs
    against ``far_alarm_runs`` of ``far_runs``) and both its own FAR and the FAR over the plants are below
    ``FAR_SEPARATION_LEVEL``. The scenario is *detected* over the uncertainty only when every sampled plant is;
    otherwise *not detected* (also when no plant is), with the plants detected counted and the worst named.
    A plant whose counted runs are too few for the test (p ≥ ``level`` even if all of them detected) is
    *undecided*, counted apart; it is not a detection.

    Parameters
    ----------
    counted, detected : array_like (count,)
        Per plant, the faulty runs off at the onset and those of them alarming at or after it (:func:`plant_counts`).
    far_runs, far_alarm_runs : int
        Fault-free runs over all sampled plants and those with any alarm.
    far_per_plant : array_like (count,)
        The FAR of each plant (:func:`per_plant_rates`; NaN: no runs).
    sensitive : bool
        False: the design's fault transfer is a numerical cancellation ("not detectable by this design").
    level : float, optional
        Significance level (default ``VERDICT_LEVEL``).

    Returns
    -------
    dict
        ``verdict`` (detected / not detected / not detectable by this design), ``over_plants`` (the verdict in
        words: "detected on all N sampled plants", "detected on k of N sampled plants (worst FDR x at plant j)",
        "not detected on any of the N sampled plants", "undecided on all N sampled plants: too few runs …"),
        ``plants``, ``plants_detected``, ``plants_undecided``,
        ``fdr_worst`` and ``worst_plant`` (the lowest per-plant FDR and its plant), ``plant_p_values``.
    """
    from fdi_cli.numerics.tail_probabilities import fisher_greater
    from fdi_cli.simulate.montecarlo import (
        DETECTED,
        FAR_SEPARATION_LEVEL,
        NOT_DETECTABLE,
        NOT_DETECTED,
        VERDICT_LEVEL,
    )

    level = VERDICT_LEVEL if level is None else level
    n1, k1 = np.asarray(counted, int), np.asarray(detected, int)
    far_j = np.asarray(far_per_plant, float)
    count = n1.size
    k0, n0 = int(far_alarm_runs), int(far_runs)
    separates = n0 > 0 and k0 / n0 < FAR_SEPARATION_LEVEL
    p = [fisher_greater([[int(a), int(n - a)], [k0, n0 - k0]]) if n and n0 else None for n, a in zip(n1, k1)]
    best = [fisher_greater([[int(n), 0], [k0, n0 - k0]]) if n and n0 else 1.0 for n in n1]
    hit = np.array([separates and q is not None and q < level and not far_j[j] >= FAR_SEPARATION_LEVEL
                    for j, q in enumerate(p)], bool)
    undecided = int(sum(1 for j in range(count) if not hit[j] and best[j] >= level))
    fdr = np.where(n1 > 0, k1 / np.maximum(n1, 1), 0.0)
    worst = int(np.argmin(fdr)) if count else None
    k = int(hit.sum())
    few = (f"too few runs per plant for the test (p ≥ {level:g} even if every run detected; more runs decide)"
           if undecided else "")
    if not sensitive:
        verdict, words = NOT_DETECTABLE, NOT_DETECTABLE
    elif count and k == count:
        verdict, words = DETECTED, f"detected on all {count} sampled plants"
    elif undecided == count:
        verdict, words = NOT_DETECTED, f"undecided on all {count} sampled plants: {few}"
    elif k:
        verdict, words = NOT_DETECTED, (f"detected on {k} of {count} sampled plants (worst FDR {fdr[worst]:.3g} "
                                        f"at plant {worst})" + (f"; {undecided} undecided: {few}" if few else ""))
    else:
        verdict, words = NOT_DETECTED, (f"not detected on any of the {count} sampled plants"
                                        + (f"; {undecided} undecided: {few}" if few else ""))
    return {"verdict": verdict, "over_plants": words, "plants": count, "plants_detected": k,
            "plants_undecided": undecided, "fdr_worst": float(fdr[worst]) if count else None, "worst_plant": worst,
            "plant_p_values": p}


def rate_spread(rates: np.ndarray, worst: str = "min") -> dict:
    """min, median and max of per-plant rates (:func:`per_plant_rates`) over the plants that have counted runs,
    the index of the worst plant (``worst``: "min" for an FDR, "max" for a FAR) and the rates per plant (None where
    a plant has no counted run)."""
    ok = np.isfinite(rates)
    per = [float(x) if np.isfinite(x) else None for x in rates]
    if not ok.any():
        return {"min": None, "median": None, "max": None, "worst_plant": None, "per_plant": per}
    idx = np.flatnonzero(ok)
    w = idx[np.argmin(rates[ok])] if worst == "min" else idx[np.argmax(rates[ok])]
    return {"min": float(np.min(rates[ok])), "median": float(np.median(rates[ok])), "max": float(np.max(rates[ok])),
            "worst_plant": int(w), "per_plant": per}


def model_set_far(unc, far_per_plant: list, count: int) -> dict:
    """A model set (multimodel uncertainty): the index of its nominal model and, with declared weights (the
    probability of each model), the FAR over the set Σ w_i FAR_i; None when a model has no runs or fewer models
    than declared were simulated (the runs are fewer than the models). ``far_per_plant``: the ``per_plant`` list of
    :func:`rate_spread` of the fault-free runs."""
    if unc.kind != "multimodel":
        return {}
    out = {"nominal_model": unc.nominal, "models_simulated": count}
    if unc.weights is not None:
        ok = count == unc.count and all(f is not None for f in far_per_plant)
        out["far_weighted"] = float(np.dot(unc.weights, far_per_plant)) if ok else None
        out["far_weighted_rule"] = "Σ w_i FAR_i over the models, the declared weights as their probabilities"
    return out


__all__ = ["model_set_far", "per_plant_rates", "count_rates", "plant_counts", "rate_spread", "sampled_plant_runs", "verdict_over_plants"]
