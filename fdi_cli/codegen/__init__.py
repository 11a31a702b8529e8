"""Deployable residual generators: the on-line detector of ``fdi monitor`` as dependency-free code.

``fdi codegen SPEC --lang c|python --out DIR`` writes the detection system of Ding (2008), Sec. 9.1 /
Fig. 1.2 (residual generator, evaluation J over a window, decision J > J_th) as a C99 module
(:mod:`fdi_cli.codegen.c`: header and source, fixed-size arrays, no allocation) or a Python/numpy
module (:mod:`fdi_cli.codegen.python`), both with an ``init`` / ``step`` API taking one sample at a time.

What is generated is exactly :class:`fdi_cli.monitor.OnlineDetector`, the implementation ``fdi monitor``
runs (so the generated code reproduces ``fdi monitor`` sample for sample):

* the discrete generator [u; y] → r; a continuous design is discretised by ZOH at the plant's ts
  (:func:`fdi_cli.model.plant.zoh`), x(k+1) = A_d x(k) + B_d z(k), r(k) = C x(k) + D z(k);
* the operating-point offsets: z = [u − u₀; y − y₀] (``--offsets`` as for ``fdi monitor``);
* the evaluation recursion of :class:`fdi_cli.evaluation.functions.OnlineEvaluator` for ``rms``
  (9.14–9.15), ``peak`` (9.1–9.3) and ``average`` (9.9–9.11), sliding window (ring buffer and running
  sum) or exponential forgetting; ``trend`` and ``chi2`` are refused by name (exit 3);
* the threshold of ``fdi design`` (or ``--threshold``): a constant, or a time series (Sec. 9.8, threshold
  generators) emitted as a table indexed by the sample count, its last value held after its end.
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdi_cli.errors import MethodNotApplicable, UsageError

#: evaluation functions the generated code implements (OnlineEvaluator's recursions)
SUPPORTED_FUNCTIONS = ("rms", "peak", "average")
#: entries of a time-varying threshold table in generated code (8 bytes each in C)
MAX_THRESHOLD_TABLE = 1_000_000
LANGUAGES = ("c", "python")


@dataclass(frozen=True)
class Deployable:
    """Everything the generated code needs: the discrete generator, offsets, evaluation, threshold."""

    name: str  #: identifier used in file and symbol names (``fdi_<name>_step``)
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    ts: float
    u0: np.ndarray  #: (k_u,) subtracted from u
    y0: np.ndarray  #: (m,) subtracted from y
    function: str  #: rms | peak | average
    nw: int  #: window samples (sliding window)
    forgetting: float | None  #: λ of exponential forgetting, or None for the sliding window
    normalise: bool  #: forgetting gain 1 − λ (True) or 1
    threshold: float | np.ndarray  #: constant, or the table over the sample index
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    residuals: tuple[str, ...]
    spec: str
    method: str
    discretised: bool  #: a continuous design, ZOH-discretised at ts

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def ku(self) -> int:
        return len(self.inputs)

    @property
    def m(self) -> int:
        return len(self.outputs)

    @property
    def nr(self) -> int:
        return self.C.shape[0]

    @property
    def width(self) -> int:
        """Entries per sample in the evaluation's ring buffer / running sum (n_r for average, else 1)."""
        return self.nr if self.function == "average" else 1

    @property
    def table(self) -> bool:
        return np.ndim(self.threshold) > 0

    def describe(self) -> list[str]:
        """Comment lines for the generated file's head."""
        kind = (f"exponential forgetting lambda = {self.forgetting!r}" + ("" if self.normalise else ", gain 1")
                if self.forgetting is not None else f"sliding window of {self.nw} samples")
        th = (f"time-varying, a table of {np.size(self.threshold)} samples (last value held)" if self.table
              else f"{float(self.threshold)!r}")
        return [f"spec {self.spec}, method {self.method}, order {self.n}, ts = {self.ts!r} s"
                + (" (continuous design, ZOH-discretised at ts)" if self.discretised else ""),
                f"inputs u = [{', '.join(self.inputs)}], outputs y = [{', '.join(self.outputs)}], "
                f"residuals r = [{', '.join(self.residuals)}]",
                f"evaluation {self.function}, {kind}; alarm when J > threshold = {th}"]


def identifier(name: str) -> str:
    """A C/Python identifier from a spec name: letters, digits and _ (others become _), lower case."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII).lower()
    if not ident or ident[0].isdigit():
        ident = "g_" + ident
    return ident


def check_name(name: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name) or keyword.iskeyword(name):
        raise UsageError(f"--name {name!r}: expected an identifier (letters, digits, _; not starting with a digit)")
    return name


def from_detector(det, *, name: str, spec: str, method: str, inputs, outputs, residuals) -> Deployable:
    """The :class:`Deployable` of an :class:`~fdi_cli.monitor.OnlineDetector`; refuses (exit 3) an
    evaluation function or threshold table the generated code does not implement."""
    if det.function not in SUPPORTED_FUNCTIONS:
        raise MethodNotApplicable("codegen", f"the evaluation function '{det.function}' is not implemented in "
                                  f"generated code (supported: {', '.join(SUPPORTED_FUNCTIONS)}); set "
                                  "evaluation.function to one of them")
    opts = det.options
    nw = max(int(opts.get("window_samples") or det.nw), 1)  # as OnlineEvaluator
    if det.threshold_series is not None:
        th = np.asarray(det.threshold_series, float).ravel()
        if th.size > MAX_THRESHOLD_TABLE:
            raise MethodNotApplicable("codegen", f"the time-varying threshold has {th.size} samples, more than "
                                      f"the {MAX_THRESHOLD_TABLE} a generated table may hold; shorten "
                                      "simulation.duration or give a constant --threshold")
        threshold = float(th[0]) if th.size and np.all(th == th[0]) else th
    else:
        threshold = float(det.threshold_value)
    if not np.isfinite(np.asarray(threshold)).all():
        raise MethodNotApplicable("codegen", "the threshold is not finite; give one with --threshold")
    g = det.system
    lam = opts.get("forgetting")
    return Deployable(name=name, A=np.array(g.A, float), B=np.array(g.B, float), C=np.array(g.C, float),
                      D=np.array(g.D, float), ts=float(det.ts), u0=np.asarray(det.u0, float).ravel(),
                      y0=np.asarray(det.y0, float).ravel(), function=det.function, nw=nw,
                      forgetting=None if lam is None else float(lam), normalise=bool(opts.get("normalise", True)),
                      threshold=threshold, inputs=tuple(inputs), outputs=tuple(outputs),
                      residuals=tuple(residuals), spec=spec, method=method, discretised=bool(det.discretised))


def deployable(spec, *, name: str | None = None, method: str | None = None, options: dict | None = None,
               offsets: str = "auto", threshold: float | None = None, runs: int | None = None,
               seed: int | None = None) -> Deployable:
    """The :class:`Deployable` of ``spec``'s first design as ``fdi monitor`` runs it (same arguments)."""
    from fdi_cli.monitor import OnlineDetector, design_for

    outcome = design_for(spec, method, options)
    det = OnlineDetector.from_spec(spec, outcome, threshold, offsets, n_runs=runs, seed=seed)
    names = list(det.residual_names) or [f"r{i + 1}" for i in range(det.system.n_outputs)]
    return from_detector(det, name=check_name(name) if name else identifier(spec.name), spec=spec.name,
                         method=outcome.result.generator.method, inputs=spec.plant.inputs,
                         outputs=spec.plant.outputs, residuals=names)


def sources(dep: Deployable, lang: str) -> dict[str, str]:
    """File name → text of the generated module in ``lang`` (c: header and source; python: one module)."""
    if lang == "c":
        from fdi_cli.codegen.c import emit_c

        return emit_c(dep)
    if lang == "python":
        from fdi_cli.codegen.python import emit_python

        return emit_python(dep)
    raise UsageError(f"--lang {lang}: expected one of {', '.join(LANGUAGES)}")


def check_out_dir(out: Path) -> Path:
    """Refuse (exit 2) an output folder that is a file or cannot be written, before any design."""
    import os

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: is a file, expected a folder for the generated sources")
    parent = out.absolute()
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"--out {out}: cannot write in {parent}")
    return out


def write_sources(files: dict[str, str], out: Path) -> list[Path]:
    """Write the generated files into ``out`` (created), each atomically; returns their paths."""
    from fdi_cli.atomic import atomic_text_file

    paths = []
    for fname, text in files.items():
        path = Path(out) / fname
        with atomic_text_file(path, newline="\n") as fh:
            fh.write(text)
        paths.append(path)
    return paths
