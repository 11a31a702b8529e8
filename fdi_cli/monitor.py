"""On-line fault detection: residual generator + evaluation + decision, one sample at a time.

The on-line form of the detection system of Ding (2008), Ch. 9 and 12 (Fig. 1.2 / Sec. 9.1: residual
generation, evaluation J = ‖r‖ over a window, decision J > J_th). :class:`OnlineDetector` keeps the
generator state, the evaluation window and the sample counter between calls, so it can be driven from
a real-time loop; fed with the samples of a batch simulation it reproduces the batch residuals,
evaluations and alarms sample for sample (same recursions as :func:`fdi_cli.simulate.lti.simulate`
and :class:`fdi_cli.evaluation.functions.OnlineEvaluator`).

Sampled implementation. A discrete generator runs as designed. A continuous generator is run as its
ZOH discretisation at the plant's ts (the inputs held between samples): the only implementation that
needs the samples alone. It equals the batch simulation of the *sampled* loop
(``generator_mode="sampled"`` in :mod:`fdi_cli.simulate.nonlinear`), not the linear batch path, whose
continuous generator sees the continuous y(t); the difference is O(ts) (e.g. a transient after steps
of u, since the u-decoupling is exact only in continuous time).

Coordinates. The generator works in the deviations of the linear model: u_dev = u − u₀, y_dev = y − y₀.
With ``offsets="auto"`` the measured data are taken as absolute values when the spec has a
``plant.nonlinear.operating_point`` (u₀ from it, y₀ = h(x₀, u₀)), and as deviations otherwise; data
whose first samples plainly contradict the choice are refused (:func:`check_coordinates`).
``fdi simulate`` writes recordings in the same convention (:mod:`fdi_cli.simulate.record`).

:func:`run_monitor` reads measured u, y from a CSV (header: ``time``, then the spec's input and output
names, any order, extra columns ignored) and writes ``time``, one column per residual, ``J``,
``threshold`` and ``alarm`` (0/1), written to a temporary file renamed into place when complete; the
output may not be the data file itself (:func:`check_out_file`).
"""

from __future__ import annotations

import csv
import math
import os
from array import array
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fdi_cli.atomic import atomic_text_file
from fdi_cli.errors import SpecError
from fdi_cli.model.linearise import operating_offsets
from fdi_cli.numerics.statespace import SS

TIME_RTOL = 1e-6
MAX_CSV_LINE = 1_000_000  #: bytes per line of a measurement CSV


@dataclass
class Sample:
    """One decision: r (runs, n_r), J (runs,), threshold, alarm (runs,) bool."""

    k: int
    r: np.ndarray
    J: np.ndarray
    threshold: float
    alarm: np.ndarray


class OnlineDetector:
    """Residual generator + evaluator + decision with state kept between samples.

    ``generator`` is the implementation form [u; y] → r (discrete, or continuous: ZOH-discretised at
    ``ts``). ``threshold`` is a number or a series over the sample index (adaptive thresholds, Sec. 9.8;
    after its end the last value is held). ``runs`` parallel streams are processed at once (arrays
    (runs, ·)); for one stream pass vectors.
    """

    def __init__(self, generator: SS, ts: float, function: str, nw: int, options: dict | None, threshold,
                 u0=None, y0=None, ku: int | None = None, runs: int = 1):
        from fdi_cli.evaluation.functions import OnlineEvaluator

        if generator.discrete:
            if not math.isclose(generator.ts, ts, rel_tol=TIME_RTOL):
                # programming error: Python API argument (from_spec passes the plant's ts, the generator's own)
                raise ValueError(f"the generator is discrete with ts = {generator.ts}, the data have ts = {ts}")
            g = generator
            self.discretised = False
        else:
            from fdi_cli.model.plant import zoh

            Ad, Bd = zoh(generator.A, generator.B, ts)
            g = SS(Ad, Bd, generator.C, generator.D, ts)
            self.discretised = True
        self.system = g
        self.ts = float(ts)
        self.function, self.nw, self.options = function, int(nw), dict(options or {})
        self.ku = int(ku if ku is not None else 0)
        self.u0 = np.zeros(self.ku) if u0 is None else np.asarray(u0, float).ravel()
        m = g.n_inputs - self.ku
        self.y0 = np.zeros(m) if y0 is None else np.asarray(y0, float).ravel()
        th = np.asarray(threshold, float)
        self.threshold_series = th if th.ndim else None
        self.threshold_value = float(th) if not th.ndim else None
        self.runs = int(runs)
        self._AT, self._BT = np.ascontiguousarray(g.A.T), np.ascontiguousarray(g.B.T)
        self._CT, self._DT = np.ascontiguousarray(g.C.T), np.ascontiguousarray(g.D.T)
        self._evaluator_args = (function, self.nw, self.options, g.n_outputs, self.runs)
        self._make_evaluator = OnlineEvaluator
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros((self.runs, self.system.n))
        self.k = 0
        self.evaluator = self._make_evaluator(*self._evaluator_args)
        self.first_alarm: np.ndarray = np.full(self.runs, -1)

    def threshold_at(self, k: int) -> float:
        if self.threshold_series is None:
            return self.threshold_value
        s = self.threshold_series
        return float(s[min(k, s.size - 1)])

    def step(self, u, y) -> Sample:
        """Process the sample (u_k, y_k) (measured; offsets removed here) and return the decision."""
        u = np.asarray(u, float).reshape(self.runs, -1) - self.u0
        y = np.asarray(y, float).reshape(self.runs, -1) - self.y0
        z = np.concatenate([u, y], axis=1)
        r = z @ self._DT
        if self.system.n:
            r = r + self.x @ self._CT
            self.x = self.x @ self._AT + z @ self._BT
        J = self.evaluator.step(r)
        th = self.threshold_at(self.k)
        alarm = J > th
        new = alarm & (self.first_alarm < 0)
        self.first_alarm[new] = self.k
        s = Sample(self.k, r, J, th, alarm)
        self.k += 1
        return s

    # ---- construction from a spec ----------------------------------------------------------------
    @classmethod
    def from_spec(cls, spec, outcome=None, threshold=None, offsets: str = "auto", runs: int = 1,
                  n_runs: int | None = None, seed: int | None = None) -> OnlineDetector:
        """The detector of the spec's first design, its evaluation and its threshold.

        ``threshold`` overrides the spec's threshold (a number); otherwise it is computed as in
        ``fdi design`` (:func:`fdi_cli.pipeline.assess` without fault scenarios).
        """
        from fdi_cli.simulate.montecarlo import window_samples

        if outcome is None:
            outcome = design_for(spec)
        gen = outcome.result.generator.system
        ev = spec.evaluation
        plant = spec.plant
        nw = window_samples(ev.get("window"), plant.ts)
        if threshold is None:
            threshold = spec_threshold(spec, outcome, n_runs, seed)["series"]
        u0, y0 = operating_offsets(spec, offsets)
        det = cls(gen, plant.ts, ev["function"], nw, ev.get("options") or {}, threshold, u0, y0, plant.ku, runs)
        det.residual_names = tuple(outcome.result.generator.residuals)
        return det


def design_for(spec, method=None, options=None):
    from fdi_cli.pipeline import design_one

    return design_one(spec, spec.designs[0], method, options)


def spec_threshold(spec, outcome, runs=None, seed=None) -> dict:
    """The threshold of ``fdi design`` for this spec and design: {"info": dict, "series": value(s)}."""
    from fdi_cli.pipeline import assess

    if spec.simulation is None:
        raise SpecError("simulation", "the threshold needs the spec's simulation section (or give a threshold)",
                        file=spec.file)
    sim = dict(spec.simulation)
    sim["scenarios"] = []
    info, _, signals = assess(replace(spec, simulation=sim), outcome, runs, seed)
    return {"info": info, "series": np.asarray(signals["threshold"], float)}


#: Samples at the start of a recording compared with the operating point (:func:`check_coordinates`).
COORDINATE_SAMPLES = 10
#: The start of a recording "is near" a point when within this fraction of its distance to the other one.
COORDINATE_RATIO = 0.1


def check_coordinates(spec, Y: np.ndarray, offsets: str, path) -> None:
    """Refuse (exit 2) data whose first samples plainly contradict ``offsets``: near 0 and far from the
    operating point y₀ while y₀ is to be subtracted (deviation data read as absolute), or near y₀ while
    nothing is subtracted (absolute data read as deviations). Needs a spec operating point; silent
    without one, or when the start is near neither."""
    nl = spec.nonlinear
    if nl is None or nl.get("operating_point") is None or Y.shape[0] == 0:
        return
    _, y0 = operating_offsets(spec, "operating-point")
    y0 = np.asarray(y0, float)
    scale = float(np.linalg.norm(y0))
    if scale == 0:
        return
    ybar = Y[:COORDINATE_SAMPLES].mean(axis=0)
    to_op, to_zero = float(np.linalg.norm(ybar - y0)), float(np.linalg.norm(ybar))
    subtract = offsets != "none"  # auto subtracts whenever the spec has an operating point, as here
    first = np.array2string(ybar, precision=4, separator=", ")
    op = np.array2string(y0, precision=4, separator=", ")
    if subtract and to_zero < COORDINATE_RATIO * to_op:
        raise SpecError("--offsets", f"the first {COORDINATE_SAMPLES} samples of y average {first}, near 0 and far from "
                        f"the operating point y₀ = {op}: the data look like deviations from it; use --offsets none",
                        file=str(path))
    if not subtract and to_op < COORDINATE_RATIO * to_zero:
        raise SpecError("--offsets", f"the first {COORDINATE_SAMPLES} samples of y average {first}, near the operating "
                        f"point y₀ = {op}: the data look absolute; use --offsets operating-point (or auto)",
                        file=str(path))


# ---- CSV ------------------------------------------------------------------------------------------

def _csv_header(header, line0, inputs, outputs, path):
    header = [h.strip() for h in header]
    if not header or header[0].lower() != "time":
        raise SpecError("header, column 1", f"the first column must be 'time', got {header[0]!r}", line0, path)
    seen = set()
    for h in header:
        if h in seen:
            raise SpecError(f"header, column {h}", "duplicate column", line0, path)
        seen.add(h)
    need = list(inputs) + list(outputs)
    missing = [c for c in need if c not in seen]
    if missing:
        raise SpecError(f"header, column {missing[0]}",
                        f"missing column(s) {', '.join(missing)}; expected time, then the spec's inputs "
                        f"({', '.join(inputs) or 'none'}) and outputs ({', '.join(outputs)})", line0, path)
    return header, [0] + [header.index(c) for c in need]


def _csv_values(row, line, header, idx, path):
    if len(row) != len(header):
        raise SpecError(f"row {line}", f"{len(row)} cells, the header has {len(header)}", line, path)
    vals = []
    for j in idx:
        cell = row[j].strip()
        try:
            v = float(cell)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            shown = repr(cell) if len(cell) <= 40 else repr(cell[:36] + " ...")
            raise SpecError(f"row {line}, column {header[j]}", f"not a finite number: {shown}", line, path)
        vals.append(v)
    return vals


def _csv_lines(fh, path):
    """The decoded lines of a CSV opened in binary, each at most :data:`MAX_CSV_LINE` bytes (so a file
    without line breaks, or a device such as /dev/zero, cannot fill the memory). UTF-8, with an optional
    byte-order mark; anything else (other encodings, binary data) is refused naming the line."""
    k = 0
    while True:
        k += 1
        raw = fh.readline(MAX_CSV_LINE + 1)
        if not raw:
            return
        if len(raw) > MAX_CSV_LINE:
            raise SpecError(f"row {k}", f"a line longer than {MAX_CSV_LINE} bytes; expected a text CSV with one "
                            "sample per line", k, path)
        try:
            line = raw.decode("utf-8-sig" if k == 1 else "utf-8")
        except UnicodeDecodeError as exc:
            raise SpecError(f"row {k}", f"not a UTF-8 text CSV (byte 0x{raw[exc.start]:02x} cannot be decoded)",
                            k, path) from None
        if "\x00" in line:
            raise SpecError(f"row {k}", "not a UTF-8 text CSV (it contains NUL bytes)", k, path)
        yield line


def read_measurements(path, inputs, outputs, ts: float):
    """(t (N,), u (N, k_u), y (N, m)) from a CSV; every defect raises :class:`SpecError` naming the file,
    the row (1-based line of the file) and the column. The CSV is UTF-8 (a byte-order mark is
    accepted), read line by line: at most :data:`MAX_CSV_LINE` bytes per line and
    :data:`~fdi_cli.spec.limits.MAX_SAMPLES` data rows."""
    from fdi_cli.spec.limits import MAX_SAMPLES

    path = str(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise SpecError("", f"cannot read the data file: {exc.strerror}", file=path) from None
    header = None
    lines, data = array("q"), array("d")  # file line of every data row; the values, row after row
    with fh:
        reader = csv.reader(_csv_lines(fh, path))
        try:
            for row in reader:
                line = reader.line_num
                if not any(c.strip() for c in row):
                    continue
                if header is None:
                    header, idx = _csv_header(row, line, inputs, outputs, path)
                    line0 = line
                    continue
                if len(lines) >= MAX_SAMPLES:
                    raise SpecError(f"row {line}", f"more than {MAX_SAMPLES} data rows; at most {MAX_SAMPLES} "
                                    "samples are read", line, path)
                data.extend(_csv_values(row, line, header, idx, path))
                lines.append(line)
        except csv.Error as exc:
            raise SpecError(f"row {reader.line_num}", f"cannot read: {exc}", reader.line_num, path) from None
    if header is None:
        raise SpecError("header", "empty file: expected a header row 'time,<inputs>,<outputs>'", file=path)
    if not lines:
        raise SpecError("row 2", "no data rows after the header", line0, path)
    arr = np.array(data, dtype=float).reshape(len(lines), len(idx))
    t = arr[:, 0]
    dt = np.diff(t)
    bad = np.flatnonzero(np.abs(dt - ts) > TIME_RTOL * ts)
    if bad.size:
        i = int(bad[0]) + 1
        line = lines[i]
        raise SpecError(f"row {line}, column time",
                        f"time step {dt[i - 1]:.9g} differs from the plant's ts = {ts:g} (relative tolerance "
                        f"{TIME_RTOL:g}); resample the data", line, path)
    ku = len(inputs)
    return t, arr[:, 1:1 + ku], arr[:, 1 + ku:]


def check_out_file(csv_out: Path, csv_in: Path) -> Path:
    """Refuse (exit 2) an output CSV that is the recording itself, a folder, or not writable — before
    any computation, so that a long design does not end in a failed write."""
    from fdi_cli.errors import UsageError

    csv_out = Path(csv_out)
    if csv_out.absolute() == Path(csv_in).absolute() or (
            csv_out.exists() and Path(csv_in).exists() and csv_out.samefile(csv_in)):
        raise UsageError(f"--out {csv_out}: is the data file itself; it would be overwritten: name another file")
    if csv_out.is_dir():
        raise UsageError(f"--out {csv_out}: is a folder, expected a CSV file name")
    parent = csv_out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"--out {csv_out}: cannot write in {parent}")
    return csv_out


def run_monitor(spec, csv_in, csv_out, *, offsets: str = "auto", threshold: float | None = None,
                method: str | None = None, options: dict | None = None, runs: int | None = None,
                seed: int | None = None) -> dict:
    """Run the on-line detector of ``spec`` over the measurements in ``csv_in``; write ``csv_out``.

    ``spec`` is a :class:`~fdi_cli.spec.Spec` or a path / benchmark name. Returns a summary dict
    (samples, alarm samples, first alarm time, threshold, whether the generator was discretised).
    """
    if not hasattr(spec, "plant"):
        from fdi_cli.spec import load_spec

        spec = load_spec(spec)
    plant = spec.plant
    t, U, Y = read_measurements(csv_in, plant.inputs, plant.outputs, plant.ts)
    check_coordinates(spec, Y, offsets, csv_in)
    outcome = design_for(spec, method, options)
    th_info = None
    if threshold is None:
        th = spec_threshold(spec, outcome, runs, seed)
        th_info, threshold = th["info"], th["series"]
    det = OnlineDetector.from_spec(spec, outcome, threshold, offsets)
    names = list(det.residual_names) or [f"r{i + 1}" for i in range(det.system.n_outputs)]
    csv_out = check_out_file(csv_out, csv_in)
    n_alarm = 0
    with atomic_text_file(csv_out) as fh:
        w = csv.writer(fh)
        w.writerow(["time", *names, "J", "threshold", "alarm"])
        for k in range(t.size):
            s = det.step(U[k], Y[k])
            a = bool(s.alarm[0])
            n_alarm += a
            w.writerow([repr(float(t[k])), *(repr(float(v)) for v in s.r[0]), repr(float(s.J[0])),
                        repr(float(s.threshold)), int(a)])
    first = int(det.first_alarm[0])
    return {"samples": int(t.size), "alarm_samples": int(n_alarm),
            "first_alarm_time": float(t[first]) if first >= 0 else None, "threshold": th_info or
            {"value": float(np.max(threshold))}, "generator_discretised": det.discretised,
            "residuals": names, "csv_out": str(csv_out)}
