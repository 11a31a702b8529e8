"""The nonlinear 'true' plant of ``plant.nonlinear`` and its linearisation at the operating point.

The benchmark nonlinear models are those of Ding (2008), Sec. 3.7.2 (inverted pendulum LIP100, eqs.
3.55–3.56) and Sec. 3.7.3 (three-tank DTS200, Torricelli model before eq. 3.66); the linear models
(3.57), (3.66) are their Jacobians at an operating point, in deviation coordinates.

Coordinates
-----------
The nonlinear state x, input u and output y are *absolute* values of the spec's state, input and
output names (physical or normalised, as the expressions are written). The linear model (A, B, C,
D, E_d, F_d, E_f, F_f) of the spec lives in deviations δx = x − x₀, δu = u − u₀, δy = y − y₀ with
(x₀, u₀) = ``operating_point`` (zeros if absent) and y₀ = h(x₀, u₀) (all faults and disturbances zero).
A spec whose states are a *linear transformation* of the physical ones (LIP100: x = T [r, Φ, ṙ, Φ̇],
T = diag(n11, n22, n33, n44)) writes the expressions in the spec's states directly, through
definitions such as ``r: "x1_r / n11"``; no schema extension is needed for that.

How faults, disturbances and noise enter (the injection rule)
-------------------------------------------------------------
A fault or single-channel disturbance whose *name appears in the expressions* (directly or through a
definition) enters only there: multiplicative faults as the parameter θ (0 = healthy), additive ones
as a signal. A name that does *not* appear is injected generically:

* actuator fault on input j:  u_j → u_j + f  (the plant sees the faulty input; the generator and
  the controller see the commanded u);
* sensor fault on output i:   y_i → y_i + f;
* process fault:              ẋ += E_f[:, c] f,  y += F_f[:, c] f   (its linear columns);
* multiplicative fault:       ẋ += θ (ΔA δx + ΔB δu),  y += θ (ΔC δx + ΔD δu);
* disturbance channel:        ẋ += E_d[:, c] d,  y += F_d[:, c] d  (multi-column groups, whose
  channel names ``g[i]`` are not identifiers, always enter this way).

Process noise enters as ẋ += B_w w and measurement noise as y += v. For discrete plants "ẋ" is
x(k+1). ``state_limits`` clip the state after every integration step (e.g. empty / overflowing tanks).

Linearisation
-------------
Central differences with a relative step h_j = ε^{1/3} max(|z_j|, 1) (truncation and round-off errors
both O(ε^{2/3}) ≈ 4e-11 relative for smooth right-hand sides). The complex step would be exact but is
not valid here: ``abs``, ``sign``, ``minimum`` and ``maximum`` (Torricelli's sgn·√|·|, pump saturation)
are not complex-analytic. All perturbed points are evaluated in one vectorised call.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import SpecError
from fdi_cli.model.expressions import ExpressionSystem

EPS13 = float(np.finfo(float).eps ** (1.0 / 3.0))


class NonlinearPlant:
    """Compiled ``plant.nonlinear`` bound to the spec's :class:`~fdi_cli.model.plant.Plant`.

    :meth:`evaluate` returns (ẋ or x(k+1), y) for arrays of shape (runs, ·); every expression is
    evaluated once for all runs (numpy broadcasting).
    """

    def __init__(self, nl: dict, plant, ctx=None):
        self.plant = plant
        self.spec = nl
        n, ku, m = plant.n, plant.ku, plant.m
        params = {k: float(v) for k, v in (nl.get("parameters") or {}).items()}
        fault_names = list(plant.fault_names)
        dist_names = [c for c in plant.disturbance_channels if c.isidentifier()]
        variables = set(plant.states) | set(plant.inputs) | set(fault_names) | set(dist_names) | {"t"}
        targets = {f"dyn:{s}": nl["dynamics"][s] for s in plant.states}
        targets.update({f"out:{o}": nl["outputs"][o] for o in plant.outputs})
        self.system = ExpressionSystem(nl.get("definitions") or {}, targets, variables, params)
        self._dyn_keys = [f"dyn:{s}" for s in plant.states]
        self._out_keys = [f"out:{o}" for o in plant.outputs]
        op = nl.get("operating_point") or {}
        self.x0 = np.asarray(op["x"], float).ravel() if op.get("x") is not None else np.zeros(n)
        self.u0 = np.asarray(op["u"], float).ravel() if op.get("u") is not None else np.zeros(ku)
        lim = nl.get("state_limits") or {}
        self.xmin = self._limit(lim.get("min"), -np.inf, n, ctx, "min")
        self.xmax = self._limit(lim.get("max"), np.inf, n, ctx, "max")
        self.has_limits = bool(np.isfinite(self.xmin).any() or np.isfinite(self.xmax).any())
        # --- the injection rule (module docstring) ----------------------------------------------
        uses = self.system.uses
        self.fault_in_expr = {f.name: uses(f.name) for f in plant.faults}
        self.act_generic, self.sens_generic, self.proc_linear, self.mult_linear = [], [], [], []
        for f in plant.faults:
            if self.fault_in_expr[f.name]:
                continue
            if f.kind == "actuator" and f.target in plant.inputs:
                self.act_generic.append((f.name, plant.inputs.index(f.target)))
            elif f.kind == "sensor" and f.target in plant.outputs:
                self.sens_generic.append((f.name, plant.outputs.index(f.target)))
            elif f.additive:  # process faults (and actuator/sensor faults given by columns): E_f, F_f
                self.proc_linear.append((f.name, plant.Ef[:, f.column].copy(), plant.Ff[:, f.column].copy()))
            else:
                z = lambda M, r, c: M if M is not None else np.zeros((r, c))  # noqa: E731
                self.mult_linear.append((f.name, z(f.dA, n, n), z(f.dB, n, ku), z(f.dC, m, n), z(f.dD, m, ku)))
        chans = list(plant.disturbance_channels)
        self.dist_symbol = [(j, c) for j, c in enumerate(chans) if c.isidentifier() and uses(c)]
        lin = [j for j in range(len(chans)) if not (chans[j].isidentifier() and uses(chans[j]))]
        self.dist_lin_cols = lin
        self.Ed_lin = plant.Ed[:, lin]
        self.Fd_lin = plant.Fd[:, lin]
        self.y0 = self.evaluate(self.x0[None], self.u0[None], 0.0)[1][0]

    @staticmethod
    def _limit(v, default, n, ctx, key):
        if v is None:
            return np.full(n, default)
        v = np.asarray(v, float).ravel()
        if v.size != n:
            msg = f"expected {n} entries (one per state), got {v.size}"
            if ctx is not None:
                raise ctx.error(("plant", "nonlinear", "state_limits", key), msg)
            raise SpecError(f"plant.nonlinear.state_limits.{key}", msg)
        return v

    # ---- evaluation ----------------------------------------------------------------------------
    def evaluate(self, x, u, t, faults: dict | None = None, d=None, w_state=None, v=None):
        """(ẋ or x(k+1), y), each (runs, ·), for absolute x (runs, n), u (runs, k_u).

        ``faults`` maps fault names to values (float or (runs,)); ``d`` (runs, k_d) the disturbance
        channels; ``w_state`` (runs, n) the process-noise term B_w w already multiplied out; ``v``
        (runs, m) the measurement noise.
        """
        plant = self.plant
        faults = faults or {}
        runs = x.shape[0]
        u_eff = u
        if self.act_generic and any(name in faults for name, _ in self.act_generic):
            u_eff = np.array(u, dtype=float, copy=True)
            for name, j in self.act_generic:
                if name in faults:
                    u_eff[:, j] = u_eff[:, j] + faults[name]
        env = {"t": t}
        for i, s in enumerate(plant.states):
            env[s] = x[:, i]
        for j, s in enumerate(plant.inputs):
            env[s] = u_eff[:, j]
        for f in plant.faults:
            env[f.name] = faults.get(f.name, 0.0)
        for j, c in self.dist_symbol:
            env[c] = d[:, j] if d is not None else 0.0
        vals = self.system.evaluate(env)
        xd = np.empty((runs, plant.n))
        for i, k in enumerate(self._dyn_keys):
            xd[:, i] = vals[k]
        y = np.empty((runs, plant.m))
        for i, k in enumerate(self._out_keys):
            y[:, i] = vals[k]
        for name, i in self.sens_generic:
            if name in faults:
                y[:, i] += faults[name]
        for name, E, F in self.proc_linear:
            if name in faults:
                fv = np.asarray(faults[name], float).reshape(-1, 1)
                xd += fv * E[None]
                y += fv * F[None]
        if self.mult_linear:
            dx = x - self.x0[None]
            du = u - self.u0[None]
            for name, dA, dB, dC, dD in self.mult_linear:
                if name in faults:
                    th = np.asarray(faults[name], float).reshape(-1, 1)
                    xd += th * (dx @ dA.T + du @ dB.T)
                    y += th * (dx @ dC.T + du @ dD.T)
        if d is not None and self.dist_lin_cols:
            dl = d[:, self.dist_lin_cols]
            xd += dl @ self.Ed_lin.T
            y += dl @ self.Fd_lin.T
        if w_state is not None:
            xd += w_state
        if v is not None:
            y += v
        return xd, y

    def clip(self, x):
        if self.has_limits:
            np.clip(x, self.xmin, self.xmax, out=x)
        return x

    def equilibrium_residual(self) -> np.ndarray:
        """ẋ(x₀, u₀) (continuous) or x(k+1) − x₀ (discrete): zero at an equilibrium."""
        xd, _ = self.evaluate(self.x0[None], self.u0[None], 0.0)
        return xd[0] - (self.x0 if self.plant.discrete else 0.0)


def _steps(z: np.ndarray, rel: float) -> np.ndarray:
    return rel * np.maximum(np.abs(z), 1.0)


def linearise(model: NonlinearPlant, x0=None, u0=None, rel_step: float = EPS13, faults: bool = True) -> dict:
    """Jacobians at (x₀, u₀) by central differences: A, B, C, D, E_d, F_d (all disturbance channels),
    E_f, F_f (additive faults, spec order of ``plant.additive_faults``) and, for multiplicative faults,
    ΔA = ∂A/∂θ, ΔB, ΔC, ΔD (central difference in θ of the Jacobians, step 1e-4).

    Ding (2008), Sec. 3.7: the printed linear benchmark models are these Jacobians.
    """
    plant = model.plant
    n, m = plant.n, plant.m
    x0 = model.x0 if x0 is None else np.asarray(x0, float).ravel()
    u0 = model.u0 if u0 is None else np.asarray(u0, float).ravel()
    jac = _jacobians(model, x0, u0, {}, rel_step)
    out = {"x0": x0, "u0": u0, **jac}
    if faults:
        add = plant.additive_faults
        Ef, Ff = np.zeros((n, len(add))), np.zeros((m, len(add)))
        for i, f in enumerate(add):
            h = 1e-4
            xp, yp = model.evaluate(x0[None], u0[None], 0.0, {f.name: h})
            xm, ym = model.evaluate(x0[None], u0[None], 0.0, {f.name: -h})
            Ef[:, i], Ff[:, i] = (xp[0] - xm[0]) / (2 * h), (yp[0] - ym[0]) / (2 * h)
        out["Ef"], out["Ff"] = Ef, Ff
        mult = {}
        for f in plant.multiplicative_faults:
            h = 1e-4
            jp = _jacobians(model, x0, u0, {f.name: h}, rel_step)
            jm = _jacobians(model, x0, u0, {f.name: -h}, rel_step)
            mult[f.name] = {k: (jp[k] - jm[k]) / (2 * h) for k in ("A", "B", "C", "D")}
        out["multiplicative"] = mult
    return out


def _jacobians(model, x0, u0, faults, rel_step) -> dict:
    plant = model.plant
    n, ku, kd = plant.n, plant.ku, plant.kd
    z0 = np.concatenate([x0, u0, np.zeros(kd)])
    nz = z0.size
    h = _steps(z0, rel_step)
    Z = np.repeat(z0[None], 2 * nz, axis=0)
    idx = np.arange(nz)
    Z[2 * idx, idx] += h
    Z[2 * idx + 1, idx] -= h
    xd, y = model.evaluate(Z[:, :n], Z[:, n:n + ku], 0.0, faults, d=Z[:, n + ku:] if kd else None)
    dF = (xd[0::2] - xd[1::2]) / (2 * h[:, None])  # (nz, n): row j = d f / d z_j
    dH = (y[0::2] - y[1::2]) / (2 * h[:, None])
    J, K = dF.T, dH.T
    return {"A": J[:, :n], "B": J[:, n:n + ku], "Ed": J[:, n + ku:], "C": K[:, :n], "D": K[:, n:n + ku],
            "Fd": K[:, n + ku:]}


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    if a.size == 0:
        return 0.0
    nb = np.linalg.norm(b)
    diff = np.linalg.norm(a - b)
    return float(diff / nb) if nb > 0 else float(diff)


def compare_linearisation(model: NonlinearPlant, x0=None, u0=None) -> dict:
    """Linearisation vs the spec's linear model: relative Frobenius mismatch ‖M_lin − M‖/‖M‖ and the
    largest entrywise difference for A, B, C, D, E_d, F_d, E_f, F_f; plus the equilibrium residual
    (the three-tank's printed point is not an equilibrium, Ding 2008, Sec. 3.7.3)."""
    plant = model.plant
    lin = linearise(model, x0, u0)
    spec = {"A": plant.A, "B": plant.B, "C": plant.C, "D": plant.D, "Ed": plant.Ed, "Fd": plant.Fd,
            "Ef": plant.Ef[:, [f.column for f in plant.additive_faults]] if plant.additive_faults else plant.Ef,
            "Ff": plant.Ff[:, [f.column for f in plant.additive_faults]] if plant.additive_faults else plant.Ff}
    rows = {}
    for k, M in spec.items():
        L = lin[k]
        rows[k] = {"relative": _rel(L, M), "max_abs": float(np.max(np.abs(L - M))) if M.size else 0.0}
    mult = {}
    for f in plant.multiplicative_faults:
        for k, M in (("A", f.dA), ("B", f.dB), ("C", f.dC), ("D", f.dD)):
            if M is not None:
                L = lin["multiplicative"][f.name][k]
                mult[f"{f.name}.d{k}"] = {"relative": _rel(L, M), "max_abs": float(np.max(np.abs(L - M)))}
    x0v = lin["x0"]
    u0v = lin["u0"]
    xd, _ = model.evaluate(x0v[None], u0v[None], 0.0)
    eq = xd[0] - (x0v if plant.discrete else 0.0)
    return {"matrices": rows, "multiplicative": mult, "linearised": lin,
            "equilibrium_residual": eq, "equilibrium_residual_norm": float(np.linalg.norm(eq)),
            "worst_relative": max((r["relative"] for r in rows.values()), default=0.0)}


def operating_offsets(spec, offsets: str = "auto"):
    """(u₀, y₀) of ``spec``'s operating point for data in absolute coordinates, or (None, None) for
    deviation data: ``offsets`` is ``auto`` (absolute when the spec has a
    ``plant.nonlinear.operating_point``), ``operating-point`` or ``none`` (``fdi monitor/simulate --offsets``)."""
    if offsets not in ("auto", "operating-point", "none"):
        raise SpecError("--offsets", f"expected auto, operating-point or none, got {offsets!r}")
    nl = spec.nonlinear
    if offsets == "none" or (offsets == "auto" and (nl is None or nl.get("operating_point") is None)):
        return None, None
    if nl is None:
        raise SpecError("plant.nonlinear", "--offsets operating-point needs plant.nonlinear.operating_point",
                        file=spec.file)
    model = NonlinearPlant(nl, spec.plant)
    return model.u0, model.y0
