"""Monte Carlo simulation of the nonlinear 'true' plant (``plant.nonlinear``), open or closed loop.

Same shape as :mod:`fdi_cli.simulate.montecarlo`: :func:`nonlinear_fault_free_runs` and
:func:`nonlinear_scenario_runs` return :class:`~fdi_cli.simulate.montecarlo.Runs` whose ``r``, ``y0``,
``u0`` are in the *deviation* coordinates of the linear model (Ding 2008, Sec. 3.7: the linear
benchmark models are linearisations at an operating point). The generator sees
u_dev = u − u₀ and y_dev = y − y₀; the plant sees u = u₀ + u_dev (+ faults, see
:mod:`fdi_cli.model.linearise` for the injection rule). The known input is u₀ + the spec's input
profile (open loop) or the reference w of the controller (closed loop).

Random inputs are drawn exactly as in the linear simulator (:func:`montecarlo._exogenous`, same
streams), so linear and nonlinear assessments of one spec use common random numbers.

Integrator: classical fixed-step RK4 with ``substeps`` steps per sample, vectorised over runs (the
state is an array (runs, n); every right-hand-side evaluation covers all runs). Why not ``solve_ivp``:
the exogenous inputs are held over each sample (ZOH, as in the linear path), so an adaptive solver must
restart at every sample (N restarts) and would adapt its step to the worst run of a stacked
runs·n-dimensional system; the Python overhead per call then dominates. RK4 on piecewise-constant
inputs converges with O(h⁴) on each sample interval; the default number of substeps keeps
h·ρ ≤ 0.25 with ρ the spectral radius of the linearised loop (local error ≲ 1e-5 relative).

Loop and generator (continuous plants):

* controller (Ding 2008, Sec. 3.6, eq. 3.45, in the normalised form of
  :class:`fdi_cli.spec.build.Controller`): ``controller_mode="continuous"`` (default) integrates its
  state together with the plant — exactly the interconnection the linear path discretises;
  ``"zoh"`` runs the ZOH-discretised controller at the samples, u held over each sample (a digital
  controller; needs D_c = 0 or a plant without feedthrough);
* generator: discrete generators run at the samples on (u_k, y_k) (as in the linear path).
  Continuous generators are integrated with the plant (``generator_mode="continuous"``, default; as the
  linear path, where the generator sees the continuous y(t)), or ZOH-discretised and run on the samples
  (``"sampled"``: the real-time implementation of :mod:`fdi_cli.monitor`, which sees samples only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.errors import NumericsError, SpecError
from fdi_cli.numerics.statespace import SS
from fdi_cli.simulate.lti import ROW_ALIGN
from fdi_cli.simulate.montecarlo import Exogenous, Runs, SimulationSetup, exogenous_runs
from fdi_cli.simulate.signals import fault_signal


@dataclass
class NonlinearAssembly:
    """What the fault-free call hands to the scenario calls (like montecarlo's Assembly)."""

    model: object  # NonlinearPlant
    linear: object  # the linear Assembly (channel slices of the exogenous inputs)
    generator: SS  # as run: continuous (joint integration) or discrete
    generator_mode: str  # "continuous" | "sampled" | "discrete"
    controller_mode: str  # "continuous" | "zoh" | "none"
    substeps: int
    x_init: np.ndarray  # absolute initial plant state


def _model(nonlinear, plant):
    from fdi_cli.model.linearise import NonlinearPlant

    if isinstance(nonlinear, NonlinearPlant):
        return nonlinear
    if nonlinear is None:
        raise SpecError("plant.nonlinear", "missing: a nonlinear simulation needs the plant.nonlinear block")
    return NonlinearPlant(nonlinear, plant)


def default_substeps(plant, controller, generator: SS, ts: float, joint_generator: bool) -> int:
    """Substeps per sample with h·ρ ≤ 0.25, ρ = spectral radius of the linearised loop (+ generator)."""
    from fdi_cli.simulate.assembly import loop_system

    if plant.discrete:
        return 1
    loop, _ = loop_system(plant, controller)
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.A)))) if loop.n else 0.0
    if joint_generator and generator.n:
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(generator.A)))))
    return max(1, int(np.ceil(ts * rho / 0.25)))


def prepare(setup: SimulationSetup, nonlinear=None, generator_mode: str = "auto",
            controller_mode: str = "continuous", substeps: int | None = None) -> NonlinearAssembly:
    from fdi_cli.simulate.assembly import assemble

    plant = setup.plant
    nonlinear = nonlinear if nonlinear is not None else getattr(setup, "nonlinear", None)
    model = _model(nonlinear, plant)
    gen = setup.generator
    asm = assemble(plant, setup.controller, gen)  # for the exogenous channel slices only
    if plant.discrete:
        if not gen.discrete:
            raise ValueError("a discrete plant needs a discrete generator")  # programming error: designs for a discrete plant are discrete
        gmode = "discrete"
    elif gen.discrete:
        gmode = "discrete"
    else:
        gmode = "continuous" if generator_mode in ("auto", "continuous") else "sampled"
        if generator_mode not in ("auto", "continuous", "sampled"):
            raise ValueError(f"unknown generator_mode {generator_mode!r}")  # programming error (caller)
        if gmode == "sampled":
            Ad, Bd = gen.domain.c2d(gen.A, gen.B, setup.ts)
            gen = SS(Ad, Bd, gen.C, gen.D, setup.ts)
    cmode = "none" if setup.controller is None else ("discrete" if plant.discrete else controller_mode)
    if cmode not in ("none", "discrete", "continuous", "zoh"):
        raise ValueError(f"unknown controller_mode {controller_mode!r}")  # programming error (caller)
    sub = int(substeps) if substeps else default_substeps(plant, setup.controller, gen, setup.ts,
                                                         gmode == "continuous")
    x_init = model.x0 + (plant.x0 if plant.x0 is not None else 0.0)
    return NonlinearAssembly(model, asm, gen, gmode, cmode, sub, x_init)


def _split_random(exo: Exogenous, asm) -> dict:
    """The random exogenous part split into the plant's d, w (process noise) and v columns."""
    out = {}
    for key in ("d", "w", "v"):
        sl = asm.inputs[key]
        idx = [i for i, c in enumerate(exo.random_cols) if sl.start <= c < sl.stop]
        out[key] = exo.random[:, :, idx] if idx and len(idx) == sl.stop - sl.start else None
    return out


@dataclass
class _Loop:
    """The fixed data of one vectorised simulation of all runs: the model, the controller K (None: open loop) in
    its mode, the generator when it is integrated with the plant, and the right-hand sides evaluated on them."""

    model: object  # NonlinearPlant
    plant: object
    K: object  # Controller or None
    gen: SS
    runs: int
    controller_mode: str
    joint_gen: bool  # the continuous generator is integrated with the plant
    S: np.ndarray | None  # selects the measured outputs the controller sees
    Kd: tuple | None  # the ZOH-discretised controller (A_d, B_d, B_w,d) in mode "zoh"

    @classmethod
    def of(cls, nasm: NonlinearAssembly, setup: SimulationSetup, runs: int) -> _Loop:
        """The loop of ``nasm``; NumericsError for a closed loop with an algebraic loop (D_c ≠ 0 and plant
        feedthrough)."""
        plant, K = setup.plant, setup.controller
        if K is not None and np.any(K.D) and np.any(plant.D):
            raise NumericsError("nonlinear closed loop with D_c != 0 and plant feedthrough (algebraic loop) "
                                "is not supported")
        Kd = None
        if K is not None and nasm.controller_mode == "zoh":
            from fdi_cli.model.plant import zoh

            Ad, Bd = zoh(K.A, np.hstack([K.B, K.Bw]), setup.ts)
            Kd = (Ad, Bd[:, :K.B.shape[1]], Bd[:, K.B.shape[1]:])
        S = np.eye(plant.m)[list(K.measured)] if K is not None else None
        return cls(nasm.model, plant, K, nasm.generator, runs, nasm.controller_mode,
                   nasm.generator_mode == "continuous", S, Kd)

    @property
    def cont_ctrl(self) -> bool:
        return self.K is not None and self.controller_mode == "continuous"

    def held(self, k: int, ref, D, W, V, fname, fsig) -> tuple:
        """The exogenous inputs of sample k, held over the sample: (faults, d_k, v_k, ref_k, B_w w_k)."""
        refk = ref[k] if ref.ndim == 2 else ref[:, k]
        dk = D[:, k] if D is not None else None
        vk = V[:, k] if V is not None else None
        wk = W[:, k] @ self.plant.Bw.T if (W is not None and self.plant.Bw is not None) else None
        faults = {fname: float(fsig[k])} if fname is not None else {}
        return faults, dk, vk, refk, wk

    def outputs(self, xk, xck, tt, held, u_hold):
        """(u_dev, y_dev, xdot) at one instant, for all runs (``u_hold``: the digital controller's output)."""
        model, K = self.model, self.K
        faults, dk, vk, refk, _ = held
        if K is None:
            u_dev = np.broadcast_to(refk, (self.runs, self.plant.ku))
        else:
            u_dev = xck @ K.C.T + refk @ K.Dw.T if self.controller_mode != "zoh" else u_hold
        u_abs = model.u0 + u_dev
        xd, y = model.evaluate(xk, u_abs, tt, faults, dk, None, vk)
        y_dev = y - model.y0
        if K is not None and self.controller_mode != "zoh" and np.any(K.D):
            u_dev = u_dev + (y_dev @ self.S.T) @ K.D.T  # plant has no feedthrough here (checked in of())
            xd, _ = model.evaluate(xk, model.u0 + u_dev, tt, faults, dk, None, vk)
        return u_dev, y_dev, xd

    def derivatives(self, xx, cc, gg, tt, held, u_hold, first=None):
        """Time derivatives of (plant, controller, generator) states with the inputs ``held``."""
        K, gen = self.K, self.gen
        refk, wk = held[3], held[4]
        if first is not None:
            ud, yd, xdd = first
        else:
            ud, yd, xdd = self.outputs(xx, cc, tt, held, u_hold)
        if wk is not None:
            xdd = xdd + wk
        cd = (cc @ K.A.T + (yd @ self.S.T) @ K.B.T + refk @ K.Bw.T) if self.cont_ctrl else None
        gd = (gg @ gen.A.T + np.hstack([ud, yd]) @ gen.B.T) if self.joint_gen else None
        return xdd, cd, gd

    def digital_control(self, x, xc, tk, held, u_hold):
        """u_k of the digital (ZOH) controller from the sample y_k (no feedthrough: y_k does not depend on u_k)."""
        K, model = self.K, self.model
        faults, dk, vk, refk, _ = held
        _, y_s = model.evaluate(x, model.u0 + u_hold, tk, faults, dk, None, vk)
        yd = (y_s - model.y0) @ self.S.T
        return xc @ K.C.T + yd @ K.D.T + refk @ K.Dw.T

    def rk4(self, x, xc, xg, tk, h, substeps, held, u_hold, first):
        """The states after one sample: RK4 over [t_k, t_k + ts) in ``substeps`` steps, the exogenous inputs held
        (``first``: the outputs already evaluated at t_k)."""
        f = self.derivatives
        for j in range(substeps):
            tt = tk + j * h
            k1 = f(x, xc, xg, tt, held, u_hold, first if j == 0 else None)
            a = [_axpy(s, 0.5 * h, d) for s, d in zip((x, xc, xg), k1)]
            k2 = f(*a, tt + 0.5 * h, held, u_hold)
            a = [_axpy(s, 0.5 * h, d) for s, d in zip((x, xc, xg), k2)]
            k3 = f(*a, tt + 0.5 * h, held, u_hold)
            a = [_axpy(s, h, d) for s, d in zip((x, xc, xg), k3)]
            k4 = f(*a, tt + h, held, u_hold)
            x = self.model.clip(x + (h / 6.0) * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]))
            if self.cont_ctrl:
                xc = xc + (h / 6.0) * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            if self.joint_gen:
                xg = xg + (h / 6.0) * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        return x, xc, xg

    def discrete_step(self, xd, xc, y_dev, held):
        """The plant and controller states at k + 1 of a discrete plant (``xd``: the model's next state)."""
        K, refk, wk = self.K, held[3], held[4]
        if wk is not None:
            xd = xd + wk
        if K is not None and self.controller_mode == "discrete":
            xc = xc @ K.A.T + (y_dev @ self.S.T) @ K.B.T + refk @ K.Bw.T
        return self.model.clip(xd), xc


def simulate_loop(nasm: NonlinearAssembly, setup: SimulationSetup, ref: np.ndarray, D=None, W=None, V=None,
                  fault: tuple[str, np.ndarray] | None = None, runs: int | None = None) -> dict:
    """One vectorised simulation of all runs: returns y, u (deviations), r, x (absolute), each (runs, N, ·).

    ``ref`` (N, k), or (runs, N, k) per run, is the known input deviation (open loop) or the reference w
    (closed loop); D, W, V
    (runs, N, ·) or None; ``fault`` = (name, f(t_k) (N,)), held over each sample.
    """
    plant, gen, t = setup.plant, nasm.generator, setup.t
    N = t.size
    if runs is None:
        runs = next((a.shape[0] for a in (D, W, V) if a is not None), 1)
    lp = _Loop.of(nasm, setup, runs)
    fname, fsig = (fault if fault is not None else (None, None))
    Y = np.empty((runs, N, plant.m))
    U = np.empty((runs, N, plant.ku))
    X = np.empty((runs, N, plant.n))
    R = np.empty((runs, N, gen.n_outputs)) if lp.joint_gen else None
    x = np.broadcast_to(nasm.x_init, (runs, plant.n)).astype(float).copy()
    xc = np.zeros((runs, lp.K.A.shape[0] if lp.K is not None else 0))
    xg = np.zeros((runs, gen.n if lp.joint_gen else 0))
    u_hold = np.zeros((runs, plant.ku))
    h = setup.ts / nasm.substeps
    with np.errstate(all="ignore"):
        for k in range(N):
            held = lp.held(k, ref, D, W, V, fname, fsig)
            if nasm.controller_mode == "zoh":
                u_hold = lp.digital_control(x, xc, t[k], held, u_hold)
            u_dev, y_dev, xd = lp.outputs(x, xc, t[k], held, u_hold)
            Y[:, k], U[:, k], X[:, k] = y_dev, u_dev, x
            if lp.joint_gen:
                R[:, k] = xg @ gen.C.T + np.hstack([u_dev, y_dev]) @ gen.D.T
            if nasm.controller_mode == "zoh":
                Ad, Bd, Bwd = lp.Kd
                xc = xc @ Ad.T + (y_dev @ lp.S.T) @ Bd.T + held[3] @ Bwd.T
            if plant.discrete:
                x, xc = lp.discrete_step(xd, xc, y_dev, held)
                continue
            if k == N - 1:
                break
            x, xc, xg = lp.rk4(x, xc, xg, t[k], h, nasm.substeps, held, u_hold, (u_dev, y_dev, xd))
    if not np.all(np.isfinite(Y)):
        raise NumericsError("nonlinear simulation diverged (non-finite outputs); check the model, the "
                            "operating point and the input amplitudes")
    if not lp.joint_gen:
        from fdi_cli.simulate.lti import simulate

        R = simulate(gen, np.concatenate([U, Y], axis=2))
    return {"y": Y, "u": U, "r": R, "x": X}


def _axpy(s, a, d):
    return s if d is None else s + a * d


def _simulate_all(setup, nasm, exo: Exogenous, fault=None) -> dict:
    """All runs of ``exo`` plus one extra deterministic run (known input only) appended after them, and zero-input
    runs up to a multiple of :data:`~fdi_cli.simulate.lti.ROW_ALIGN` rows (a run's result then does not depend on
    how many runs share the vectorised steps)."""
    parts = _split_random(exo, nasm.linear)
    runs = exo.random.shape[0]
    rows = runs + 1 + (-(runs + 1) % ROW_ALIGN)

    def padded(a):
        if a is None:
            return None
        return np.concatenate([a, np.zeros((rows - runs,) + a.shape[1:])], axis=0)

    out = simulate_loop(nasm, setup, exo.common, padded(parts["d"]), padded(parts["w"]), padded(parts["v"]),
                        fault, runs=rows)
    return {k: v[:runs + 1] for k, v in out.items()}


def _runs(setup, out) -> Runs:
    r, y, u = out["r"], out["y"], out["u"]
    return Runs(setup.t, r[:-1], y[0], u[0], {"r_known_input": np.zeros_like(r[-1]), "r_nominal": r[-1],
                                             "y_nominal": y[-1], "x_abs0": out["x"][0]})


def nonlinear_fault_free_runs(setup: SimulationSetup, stream: int, nonlinear=None, *, generator_mode="auto",
                              controller_mode="continuous", substeps=None, span=None):
    """Fault-free runs of the nonlinear plant: (Runs, NonlinearAssembly, Exogenous), as
    :func:`fdi_cli.simulate.montecarlo.fault_free_runs`.

    ``nonlinear`` is the spec's ``plant.nonlinear`` dict (or a compiled NonlinearPlant; default
    ``setup.nonlinear`` if the setup carries one). ``Runs.extra["r_known_input"]`` is zero: the pipeline's
    numerical floor must come from the *linear* known-input response (in the nonlinear plant the known
    input leaves a genuine model-mismatch residual, reported as ``extra["r_nominal"]``: the deterministic
    run with the known input only). ``span`` = (lo, hi): only those runs (whole run blocks,
    :func:`~fdi_cli.simulate.montecarlo.exogenous_runs`).
    """
    nasm = prepare(setup, nonlinear, generator_mode, controller_mode, substeps)
    exo = exogenous_runs(setup, nasm.linear, stream, *(span or (0, None)))
    return _runs(setup, _simulate_all(setup, nasm, exo)), nasm, exo


def nonlinear_scenario_runs(setup: SimulationSetup, scenario: dict, base: Runs, nasm: NonlinearAssembly,
                            exo: Exogenous) -> Runs:
    """Residuals of every run under one fault scenario (same random inputs as the fault-free runs).

    Additive and multiplicative faults alike act on the nonlinear plant (a θ(t) in the expressions or
    the generic injection), so every scenario is a full re-simulation.
    """
    fsig = fault_signal(scenario, setup.t)
    out = _simulate_all(setup, nasm, exo, (scenario["fault"], fsig))
    return _runs(setup, out)
