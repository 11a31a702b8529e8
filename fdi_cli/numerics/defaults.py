"""The one home of fdi's numerical tolerances (in the style of python-control's ``config.defaults``).

Every tolerance that *decides* something — a rank, stability, exact decoupling, whether a computed
solution verifies — is a named entry here with its value and what it decides relative to what.
Library code reads the value at call time (``defaults["rank_rtol"]``), so an override applies to
everything computed while it is in force:

>>> from fdi_cli.numerics import defaults as nd
>>> nd.set(rank_rtol=1e-8)                    # for the rest of the process
>>> with nd.override(stability=1e-7): ...     # for a block
>>> nd.reset()                                # back to the values below

The spec layer calls :func:`apply_overrides` with a spec's ``numerics:`` mapping; unknown names and
values that are not numbers in (0, 1) raise :class:`~fdi_cli.errors.SpecError` naming the key.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass

from fdi_cli.errors import SpecError


@dataclass(frozen=True)
class Default:
    """A named tolerance: its built-in value and what it decides (relative to what)."""

    name: str
    value: float
    doc: str


_BUILTIN: tuple[Default, ...] = (
    Default("rank_rtol", 1e-9,
            "rank decisions on scaled data (normal rank, parity and Toeplitz matrices, staircase forms, "
            "supremal subspaces, feedthrough rank): a singular value ≤ rank_rtol·σ_max counts as zero"),
    Default("stability", 1e-12,
            "asymptotic stability of a pole λ (an eigenvalue, accurate to about eps·‖A‖): continuous time "
            "Re λ < −stability·max(1, max|λ|), discrete time |λ| < 1 − stability (numerics.stability)"),
    Default("zero_stability", 1e-9,
            "as stability for invariant/transmission zeros and polynomial roots (generalised eigenvalues of "
            "a system pencil, less accurate than poles): stable when Re z < −zero_stability·max(1, max|z|) "
            "(CT), |z| < 1 − zero_stability (DT)"),
    Default("boundary_rtol", 1e-7,
            "an invariant zero lies on the stability boundary (the rank conditions of the Riccati-based "
            "designs fail there): |Re z| ≤ boundary_rtol·|z| (CT), ||z| − 1| ≤ boundary_rtol (DT)"),
    Default("riccati_rtol", 1e-8,
            "accepted residual of a Riccati solution, relative to the norms of its terms"),
    Default("lyapunov_rtol", 1e-8,
            "accepted residual of a Lyapunov (gramian) solution, relative to the norms of its terms"),
    Default("psd_rtol", 1e-8,
            "a gramian or Riccati solution is positive semidefinite when λ_min ≥ −psd_rtol·scale "
            "(scale: its largest eigenvalue)"),
    Default("equation_rtol", 1e-8,
            "a design verifies when the residuals of its defining equations (Luenberger / invariance / "
            "output equations, block structures) are below this, each relative to its terms"),
    Default("decoupling_rtol", 1e-8,
            "a residual is decoupled from the unknown inputs d (or from the faults a bank decouples) when "
            "their relative transfer to it (uncancelled terms |R||G|, scale-free) is ≤ this"),
    Default("known_input_rtol", 1e-9,
            "a residual is decoupled from the known inputs u when their relative transfer to it is ≤ this "
            "(u is cancelled by construction, so this is tighter than decoupling_rtol)"),
    Default("sensitivity_rtol", 1e-8,
            "a fault is seen by a residual when its relative transfer exceeds this"),
    Default("transfer_floor_rtol", 1e-6,
            "model.internal.relative_transfer: floor of the denominator, relative to ‖R_y‖‖G‖ (a channel the "
            "residual ignores; rounding of ~1e-14 of that scale reads as decoupling_rtol)"),
    Default("fault_gain_rtol", 1e-7,
            "a fault is seen by a parity vector when ‖v̂ Ĥ_f,i‖/‖v̂‖ exceeds this (scaled, unit columns)"),
    Default("diagonal_rtol", 1e-8,
            "f → r is diagonal (isolation) when the largest off-diagonal gain is ≤ this times the "
            "smallest diagonal one"),
    Default("postfilter_diagonal_rtol", 1e-6,
            "as diagonal_rtol for a design that closes with a frequency-domain post-filter (its "
            "realisation carries the post-filter's rounding)"),
    Default("lmi_margin", 1e-9,
            "strictness margin of the LMIs (X ≻ 0 is posed as X ⪰ lmi_margin·scale·I; on normalised data, "
            "small against optima of order 1e-5 such as a small squared H− index)"),
    Default("lmi_verify_rtol", 1e-7,
            "an LMI solution verifies when λ_min(±M) ≥ −lmi_verify_rtol·‖M‖ for every constraint"),
    Default("lmi_verify_rtol_coarse", 1e-6,
            "as lmi_verify_rtol for the LMIs that are solved to a lower accuracy: the norm-based threshold "
            "LMIs of Ch. 9 (their blocks mix the residual dynamics with the uncertainty channels) and the "
            "mean-square stability cross-check of Lemma 8.4"),
    Default("claim_rtol", 1e-6,
            "a claimed optimum (an H2 or co-inner check of a design) must agree with its recomputation to "
            "this relative accuracy"),
    Default("imag_axis_rtol", 1e-6,
            "a Hamiltonian eigenvalue λ counts as on the imaginary axis when |Re λ| < imag_axis_rtol·"
            "max(1, max|λ|) (H∞ norm iterations)"),
    Default("hinf_rtol", 1e-9,
            "relative accuracy to which the H∞ norm iterations bracket the norm"),
    Default("gramian_balance_rtol", 1e-8,
            "gramian (internal) balancing is skipped for a system whose Hankel singular values satisfy "
            "σ_min ≤ this·σ_max (close to non-minimal: the transformation would be ill-conditioned)"),
    Default("fir_tail_rtol", 1e-10,
            "an FIR approximation's degree suffices when its DFT tail is below this (relative)"),
    Default("linearisation_rtol", 0.05,
            "a nonlinear plant's linearisation at the operating point matches the spec's linear model when every "
            "matrix agrees to this relative (Frobenius) mismatch; beyond it the linear design assessed on the "
            "nonlinear plant is warned about (console and result.json warnings)"),
    Default("growth_limit", 2.0,
            "a sampled installation (plant, controller, generator) whose fastest mode grows by more than this "
            "factor over one simulated run is unstable for the assessment: the FAR and FDR over the sampled "
            "plants are then warned about (they measure the instability, not the residual generator)"),
    Default("exact_decoupling_rtol", 1e-9,
            "a residual of an exact-decoupling synthesis (the nullspace core, the structure bank) verifies when "
            "u, d and the decoupled faults reach it with a relative transfer ≤ this (the composed generator "
            "and plant at random points, ‖Q(p)[G(p); I]‖ over ‖Q(p)‖‖[G(p); I]‖)"),
    Default("reduction_rtol", 1e-10,
            "a reduced realisation of a composed transfer (an observer-form generator's fault channel in error "
            "coordinates, model.internal) replaces the full composition when their frequency responses agree to "
            "this at random points, relative to the uncancelled size ‖|R_y| |G_f|‖"),
    Default("zero_gain_rtol", 1e-9,
            "a steady-state fault gain ‖R_f(0)‖ counts as zero when it is at most this times the fault's "
            "largest gain on the frequency grid (smallest detectable constant fault)"),
    Default("collapse_rtol", 1e-3,
            "a robust design's post-filter (‖V‖₂) or nominal fault response (‖f → r‖∞) below this fraction of "
            "the reference model's has collapsed: r ≈ 0 tracks r_ref only trivially"),
    Default("direct_lft_rtol", 1e-12,
            "relative size of a norm-bounded Δ's direct loop H·D_c·F (closed loop) above which Lemma 8.1 "
            "does not apply"),
    Default("brl_coordinates_reg", 1e-4,
            "regularisation of the output-aware LMI coordinates (numerics.lmi.brl_coordinates): the weight, "
            "relative to the observability gramian over γ, of the Lyapunov matrix that covers the unobservable "
            "directions; 1e-4 certified the closed-loop reference-model error systems (κ(T) ≤ 100) where 1e-2 "
            "was looser"),
    Default("brl_coordinates_margin_limit", 1e3,
            "the output-aware LMI coordinates (numerics.lmi.system_coordinates) are kept at |det T| = 1 while the "
            "Lyapunov matrix there (about c²·I) is at least this many times the LMIs' strictness margin "
            "(lmi_margin × data scale), else T maps it to I. Measured c² / margin on the reference-model error "
            "systems of bench/lmi_uncertain.py: the interior-point method stopped without convergence at |det T| = 1 "
            "at 8.8 (n = 8, 32 vertices) and on three of its single vertices at 38, 65 and 138; the seeded plants of "
            "part 2 with n ≤ 6 (≥ 5.4e3) keep |det T| = 1 and their refinement (which certified lower γ there than "
            "from the coordinates mapping it to I: 0.50 against 0.75 of the unified worst-vertex gain on seed 9)"),
    Default("gamma_search_rtol", 1e-2,
            "the default γ search of hminus-hinf-polytopic ends when its bracket [lo, hi] (lo without, hi with a "
            "verified solution) satisfies hi ≤ lo·(1 + gamma_search_rtol)"),
    Default("refine_rtol", 1e-3,
            "analysis/synthesis refinement rounds end when a round lowers the certified γ by less than "
            "this (relative)"),
    Default("certificate_split_rtol", 1e-2,
            "the robust gain certificate of an exported generator (analysis.robust_generators.generator_hinf_bound) "
            "tries the piecewise parameter-dependent bound only when the common-P bound exceeds the worst vertex "
            "gain (a lower bound of every certificate) by more than this (relative): on the closed-loop n = 6 "
            "multi-model test the common-P bound 1.00366 is 0.1 % above the worst vertex gain 1.00265, and the "
            "split (extended-BRL solves of 692 unknowns, 20 s of CPU) did not lower it"),
)

_BY_NAME: dict[str, Default] = {d.name: d for d in _BUILTIN}


class Defaults(Mapping):
    """The current values, read as ``defaults[name]`` (a read-only mapping; change with :func:`set`)."""

    def __init__(self) -> None:
        self._values = {d.name: d.value for d in _BUILTIN}

    def __getitem__(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise KeyError(_unknown(name)) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Defaults({self._values!r})"


defaults = Defaults()


def _unknown(name: str) -> str:
    return f"unknown numerical tolerance '{name}' (known: {', '.join(sorted(_BY_NAME))})"


def _checked(name: str, value) -> float:
    if name not in _BY_NAME:
        raise KeyError(_unknown(name))
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not 0 < value < 1:
        # programming error: a Python API argument (apply_overrides turns it into a SpecError for a spec)
        raise ValueError(f"tolerance '{name}' must be a number in (0, 1), got {value!r}")
    return float(value)


def resolve(name: str, value: float | None) -> float:
    """``value`` if given, else the current value of the tolerance ``name`` (for ``rtol=None`` arguments)."""
    return defaults[name] if value is None else value


def describe(name: str) -> Default:
    """The built-in entry (value and documentation) of ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(_unknown(name)) from None


def table() -> list[dict]:
    """Every tolerance: name, current value, built-in value, meaning."""
    return [{"name": d.name, "value": defaults[d.name], "default": d.value, "meaning": d.doc} for d in _BUILTIN]


def set(**values: float) -> None:  # noqa: A001 - the python-control style name of the API
    """Override tolerances for the rest of the process (``set(rank_rtol=1e-8)``); KeyError names an unknown
    one, ValueError a value outside (0, 1)."""
    checked = {k: _checked(k, v) for k, v in values.items()}
    defaults._values.update(checked)


def reset(*names: str) -> None:
    """Restore the built-in values of ``names`` (all when none is given)."""
    for name in names or tuple(_BY_NAME):
        defaults._values[name] = describe(name).value


@contextmanager
def override(values: Mapping[str, float] | None = None, **kw: float):
    """Context manager: the tolerances given hold inside the block, the previous values after it."""
    new = {**(values or {}), **kw}
    old = {k: defaults[k] for k in new if k in _BY_NAME}
    set(**new)
    try:
        yield defaults
    finally:
        defaults._values.update(old)


def apply_overrides(values: Mapping, path: str = "numerics") -> dict[str, float]:
    """Apply a spec's ``numerics:`` mapping; returns the previous values (pass them to :func:`set` to
    restore). A name that is not a tolerance, or a value that is not a number in (0, 1), raises
    :class:`~fdi_cli.errors.SpecError` at ``path.name``; nothing is changed then."""
    if not isinstance(values, Mapping):
        raise SpecError(path, f"must be a mapping of tolerance names to numbers (known: {', '.join(sorted(_BY_NAME))})")
    checked = {}
    for name, value in values.items():
        try:
            checked[name] = _checked(str(name), value)
        except KeyError:
            raise SpecError(f"{path}.{name}", _unknown(str(name))) from None
        except ValueError as exc:
            raise SpecError(f"{path}.{name}", str(exc)) from None
    old = {k: defaults[k] for k in checked}
    defaults._values.update(checked)
    return old


__all__ = ["Default", "Defaults", "apply_overrides", "defaults", "describe", "override", "resolve", "reset", "set", "table"]
