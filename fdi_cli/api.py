"""The Python API: ``import fdi_cli as fdi`` — specs, designs, checks, exports and code generation from
Python and Jupyter, on the same pipeline as the command line (``fdi design/check/export/codegen``).

>>> import fdi_cli as fdi
>>> res = fdi.design("dc_motor", runs=20)          # doctest: +SKIP
>>> res.generator.to_control()                      # doctest: +SKIP

Entry points: :func:`load_spec` (a path, a benchmark name or a spec dict), :func:`design`
(:func:`fdi_cli.pipeline.run_design`; the result's ``json`` is ``fdi design --json`` without the report
paths), :func:`check` (``fdi check --json``), :func:`export` (``fdi export --json``), :func:`generate_code`
(``fdi codegen``), :func:`plant_from_control` (a spec dict from a python-control ``StateSpace`` or
``TransferFunction``) and :func:`to_control` (a generator as a python-control ``StateSpace``).
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdi_cli.errors import SpecError, UsageError


def load_spec(source):
    """Read, validate and build a spec.

    Parameters
    ----------
    source : str, pathlib.Path, dict or Spec
        A YAML file, the name of a bundled benchmark (``"three_tank"``), a spec as a dict (the YAML
        structure, e.g. from :func:`plant_from_control`), or an already loaded spec (returned as is).

    Returns
    -------
    fdi_cli.spec.Spec
        The validated spec. A defect raises :class:`fdi_cli.errors.SpecError` naming its path.

    Examples
    --------
    >>> import fdi_cli as fdi
    >>> fdi.load_spec("dc_motor").plant.outputs
    ('y_Umeas',)
    """
    if hasattr(source, "plant") and hasattr(source, "designs"):
        return source
    if isinstance(source, dict):
        from fdi_cli.spec.build import build_spec
        from fdi_cli.spec.format import SPEC
        from fdi_cli.spec.schema import Context

        ctx = Context(file="<dict>")
        spec = build_spec(SPEC.validate(_systems_as_matrices(source), (), ctx), ctx)
        spec.file = None
        return spec
    if isinstance(source, str | Path):
        from fdi_cli.spec import load_spec as load

        return load(source)
    raise SpecError("", f"expected a spec file, a benchmark name or a spec dict, got {type(source).__name__}")


def _systems_as_matrices(source: dict) -> dict:
    """``source`` with the python-control systems of ``uncertainty.multimodel.models`` (``StateSpace`` or
    ``TransferFunction``, inputs: the plant's known inputs, disturbance channels, process faults) replaced by their
    matrices in the plant's signal partition (:func:`fdi_cli.model.model_set.model_from`)."""
    models = ((source.get("uncertainty") or {}).get("multimodel") or {}).get("models")
    if not isinstance(models, list) or all(isinstance(mo, dict) for mo in models):
        return source
    from fdi_cli.model.model_set import model_from
    from fdi_cli.spec.format import SPEC
    from fdi_cli.spec.plant_section import build_plant
    from fdi_cli.spec.schema import Context

    ctx = Context(file="<dict>")
    plant_part = {k: source[k] for k in ("fdi", "name", "plant", "disturbances", "noise", "faults") if k in source}
    plant = build_plant(SPEC.validate(plant_part, (), ctx), ctx)
    converted = []
    for i, mo in enumerate(models):
        got = None if isinstance(mo, dict) else model_from(mo, plant, f"uncertainty.multimodel.models[{i}]")
        converted.append(mo if got is None else {k: np.asarray(M).tolist() for k, M in got.items()})
    unc = dict(source["uncertainty"])
    unc["multimodel"] = {**unc["multimodel"], "models": converted}
    return {**source, "uncertainty": unc}


@dataclass(frozen=True)
class Generator:
    """A residual generator [u; y] → r as state space (its implementation form, ``fdi export``)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    ts: float | None  #: None: continuous time
    inputs: tuple[str, ...]  #: the plant's inputs, then its outputs
    outputs: tuple[str, ...]  #: the residuals
    method: str

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def to_control(self):
        """The generator as a python-control ``StateSpace`` (continuous, or discrete with ``dt = ts``),
        inputs and outputs named."""
        return to_control(self)

    def __repr__(self) -> str:
        dom = "continuous" if self.ts is None else f"discrete, ts = {self.ts:g}"
        return (f"Generator({self.method}, order {self.order}, {dom}, [{', '.join(self.inputs)}] → "
                f"[{', '.join(self.outputs)}])")


def to_control(generator):
    """A residual generator as a python-control ``StateSpace``.

    Parameters
    ----------
    generator : Generator or dict
        :attr:`DesignResult.generator`, or the dict of :func:`export` / ``fdi export --json``.

    Returns
    -------
    control.StateSpace
        ``dt = 0`` for a continuous generator, ``dt = ts`` for a discrete one.

    Examples
    --------
    >>> import fdi_cli as fdi
    >>> g = fdi.to_control(fdi.export("dc_motor"))
    >>> g.ninputs, g.noutputs
    (2, 1)
    """
    import control

    if isinstance(generator, dict):
        generator = generator_from_export(generator)
    return control.ss(generator.A, generator.B, generator.C, generator.D, 0 if generator.ts is None else generator.ts,
                      inputs=list(generator.inputs), outputs=list(generator.outputs))


def generator_from_export(exported: dict) -> Generator:
    """The :class:`Generator` of an :func:`export` dict (``fdi export --json``).

    Parameters
    ----------
    exported : dict
        ``A`` (n_g × n_g), ``B`` (n_g × (k_u + m)), ``C``, ``D``, ``domain``, ``ts``, ``inputs``,
        ``outputs``, ``method`` as :func:`export` writes them.

    Returns
    -------
    Generator
    """
    def mat(k):
        return np.asarray(exported[k], float)

    n = np.size(exported["A"]) and len(exported["A"])
    ni, no = len(exported["inputs"]), len(exported["outputs"])
    return Generator(mat("A").reshape(n, n), mat("B").reshape(n, ni), mat("C").reshape(no, n), mat("D").reshape(no, ni),
                     None if exported["domain"] == "continuous" else float(exported["ts"]),
                     tuple(exported["inputs"]), tuple(exported["outputs"]), exported["method"])


class DesignResult:
    """The outcome of :func:`design`: ``json`` (``fdi design --json`` without report paths),
    ``generator``, ``outcome`` (the pipeline's :class:`~fdi_cli.pipeline.Outcome`); a summary as
    ``repr`` and, in Jupyter, as an HTML table."""

    def __init__(self, outcome, result: dict):
        self.outcome = outcome
        self.json = result

    @property
    def generator(self) -> Generator:
        d = self.outcome.primary
        g = d.result.generator
        p = self.outcome.spec.plant
        s = g.system
        return Generator(s.A, s.B, s.C, s.D, s.ts, tuple(p.inputs) + tuple(p.outputs), tuple(g.residuals), g.method)

    @property
    def method(self) -> str:
        return self.json["design"]["method"]

    @property
    def threshold(self) -> float | None:
        return (self.json.get("threshold") or {}).get("value")

    @property
    def far(self) -> float | None:
        return (self.json.get("assessment") or {}).get("far")

    @property
    def verdicts(self) -> dict:
        """Scenario → {verdict, fdr, median_delay, ...} (``assessment.verdict``)."""
        return (self.json.get("assessment") or {}).get("verdict") or {}

    @property
    def requirements_met(self) -> bool:
        return bool(self.json["requirements_met"])

    def _lines(self) -> tuple[str, list[tuple[str, str]], list[tuple[str, str, str, str]]]:
        d = self.json["design"]
        head = f"{self.json['spec']}: method {d['method']}, order {d['order']}, {d['domain']}"
        from fdi_cli.report.status import requirement_status

        rows = [("requirements", requirement_status(self.json))]
        th = self.json.get("threshold")
        if th:
            rows.append(("threshold", f"{th['value']:.6g} ({th['method']}, {th['function']}, window {th['window']:g} s)"))
        a = self.json.get("assessment")
        if a:
            rows.append(("FAR", f"{a['far']:.4g} over {a['runs']} runs (seed {a['seed']})"))
            over = (a.get("uncertainty") or {}).get("verdict") or {}
            if over:  # the verdict over the sampled plants: detected only on every one of them
                rows.append(("sampled plants", "; ".join(f"{n} {v.get('over_plants', v['verdict'])}"
                                                         for n, v in over.items())))
        scen = [(name, v["verdict"], f"{v['fdr']:.4g}", "–" if v["median_delay"] is None else f"{v['median_delay']:.4g} s")
                for name, v in self.verdicts.items()]
        return head, rows, scen

    def __repr__(self) -> str:
        head, rows, scen = self._lines()
        out = [head] + [f"  {k}: {v}" for k, v in rows]
        out += [f"  {n:<28} {v:<29} FDR {f}  median delay {dl}" for n, v, f, dl in scen]
        return "\n".join(out)

    def _repr_html_(self) -> str:
        e = html.escape
        head, rows, scen = self._lines()
        out = [f"<div><strong>{e(head)}</strong>", "<table>"]
        out += [f"<tr><th style='text-align:left'>{e(k)}</th><td style='text-align:left'>{e(v)}</td></tr>"
                for k, v in rows]
        out.append("</table>")
        if scen:
            out.append("<table><tr><th>scenario</th><th>verdict</th><th>FDR</th><th>median delay</th></tr>")
            out += [f"<tr><td>{e(n)}</td><td>{e(v)}</td><td>{e(f)}</td><td>{e(dl)}</td></tr>" for n, v, f, dl in scen]
            out.append("</table>")
        return "\n".join(out) + "</div>"


def design(spec, method: str | None = None, options: dict | None = None, runs: int | None = None,
           seed: int | None = None, all_methods: bool = False, simulate: bool = True) -> DesignResult:
    """Design, threshold and assess a spec (``fdi design``, without writing a report).

    Parameters
    ----------
    spec : str, pathlib.Path, dict or Spec
        Anything :func:`load_spec` accepts.
    method : str, optional
        The design method (``fdi methods``); default the spec's, or the objective-driven selection.
    options : dict, optional
        Method option overrides (``-o key=value``).
    runs, seed : int, optional
        Monte Carlo runs and random seed (override the spec's).
    all_methods : bool
        A spec without a method: assess expensive candidates too (``--all-methods``).
    simulate : bool
        False: design only, no threshold and no assessment.

    Returns
    -------
    DesignResult
        ``.json`` equals ``fdi design --json`` except ``report`` (no report is written).

    Examples
    --------
    >>> import fdi_cli as fdi
    >>> res = fdi.design("dc_motor", runs=20)
    >>> res.method, res.generator.order
    ('fdf', 3)
    """
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.jsonout import finite_json, result_json

    s = load_spec(spec)
    out = run_design(s, method=method, options=options, runs=runs, seed=seed, simulate=simulate,
                     include_expensive=all_methods)
    return DesignResult(out, finite_json(result_json(out)))


def check(spec) -> dict:
    """Structural detectability, isolability, identifiability and decoupling (``fdi check --json``;
    Ding 2008, Ch. 4 and Sec. 6.2).

    Parameters
    ----------
    spec : str, pathlib.Path, dict or Spec
        Anything :func:`load_spec` accepts.

    Returns
    -------
    dict
        The ``fdi check --json`` document: ``spec``, ``detectable`` (fault → bool), isolability,
        identifiability and decoupling tables.

    Raises
    ------
    SpecError
        An invalid spec (exit 2).
    UsageError
        Structural analysis unavailable in this build.

    Examples
    --------
    >>> import fdi_cli as fdi
    >>> fdi.check("dc_motor")["detectable"]["f_S1"]
    True
    """
    from fdi_cli.pipeline import run_check
    from fdi_cli.report.jsonout import finite_json, jsonable

    s = load_spec(spec)
    res = run_check(s)
    if res is None:
        raise UsageError("structural analysis is not available in this build")
    return finite_json(jsonable({"spec": s.name, **res}))


def export(spec, method: str | None = None, options: dict | None = None) -> dict:
    """The designed generator [u; y] → r as state space (``fdi export --json``), the implementation form of
    the spec's design (Ding 2008, Sec. 5.1).

    Parameters
    ----------
    spec : str, pathlib.Path, dict or Spec
        Anything :func:`load_spec` accepts.
    method : str, optional
        The design method (``fdi methods``); default the spec's.
    options : dict, optional
        Method option overrides (``-o key=value``).

    Returns
    -------
    dict
        As :func:`exported`: ``A`` (n_g × n_g), ``B`` (n_g × (k_u + m)), ``C`` (n_r × n_g),
        ``D`` (n_r × (k_u + m)), ``domain``, ``ts``, ``inputs``, ``outputs``, ``matrices``, ``certificate``.

    Raises
    ------
    SpecError
        An invalid spec or option (exit 2).
    MethodNotApplicable
        The method does not apply to the plant (exit 3, the failed condition named).
    NumericsError
        A solver failed or the design did not verify (exit 3).

    Examples
    --------
    >>> import fdi_cli as fdi
    >>> g = fdi.export("dc_motor")
    >>> g["inputs"], g["outputs"]
    (['u_Iref', 'y_Umeas'], ['r1'])
    """
    from fdi_cli.pipeline import design_one

    s = load_spec(spec)
    return exported(s, design_one(s, s.designs[0], method, options))


def exported(spec, outcome) -> dict:
    """The dict of :func:`export` (``fdi export --json``) for a design already made.

    Parameters
    ----------
    spec : fdi_cli.spec.Spec
        The loaded spec (:func:`load_spec`).
    outcome : fdi_cli.pipeline.DesignOutcome
        Its design (:func:`fdi_cli.pipeline.design_one`).

    Returns
    -------
    dict
        ``spec``, ``method``, ``domain``, ``ts``, ``inputs`` (the plant's inputs, then its outputs),
        ``outputs`` (the residuals), ``A`` (n_g × n_g), ``B`` (n_g × (k_u + m)), ``C`` (n_r × n_g),
        ``D`` (n_r × (k_u + m)), the design's ``matrices``, its robustness ``certificate`` and the residual
        ``scaling`` applied after the design; infinities are null, listed under ``infinite``.
    """
    from fdi_cli.design.robust.certificates import certificate
    from fdi_cli.report.jsonout import finite_json, jsonable

    s, d = spec, outcome
    g = d.result.generator
    sysg = g.system
    return finite_json(jsonable({"spec": s.name, "method": g.method, "domain": g.domain, "ts": sysg.ts,
                     "inputs": list(s.plant.inputs) + list(s.plant.outputs), "outputs": list(g.residuals),
                     "A": sysg.A, "B": sysg.B, "C": sysg.C, "D": sysg.D,
                     "matrices": {k: v for k, v in g.matrices.items()},
                     "certificate": certificate(d.result.checks, s.plant), "scaling": d.scaling,
                     "groups": g.bank_layout()}))


def check_mat_path(path: Path) -> Path:
    """Refuse (exit 2) a ``--format mat`` output that is a folder, lacks ``.mat`` or cannot be written.

    Parameters
    ----------
    path : pathlib.Path
        The requested output file.

    Returns
    -------
    pathlib.Path
        ``path``, checked.

    Raises
    ------
    UsageError
        Naming the problem with ``--out``.
    """
    import os

    path = Path(path)
    if path.suffix != ".mat":
        raise UsageError(f"--out {path}: a MATLAB file name must end in .mat")
    if path.is_dir():
        raise UsageError(f"--out {path}: is a folder, expected a .mat file name")
    if not path.absolute().parent.is_dir() or not os.access(path.absolute().parent, os.W_OK | os.X_OK):
        raise UsageError(f"--out {path}: cannot write in {path.absolute().parent}")
    return path


def write_mat(path: Path, exported: dict) -> None:
    """The exported generator as a MATLAB file (scipy.io.savemat, format 5).

    Variables A, B, C, D, ts (0 for a continuous generator, as MATLAB's ``ss``), inputs, outputs (cell
    arrays of names), method, domain, spec. In MATLAB: ``g = load(f); sys = ss(g.A, g.B, g.C, g.D, g.ts,
    'InputName', g.inputs, ...)``. Written whole (a temporary file renamed).

    Parameters
    ----------
    path : pathlib.Path
        The ``.mat`` file (:func:`check_mat_path`).
    exported : dict
        The :func:`export` dict.
    """
    from scipy.io import savemat

    g = generator_from_export(exported)

    def cell(names):
        arr = np.empty((len(names), 1), dtype=object)
        arr[:, 0] = list(names)
        return arr

    tmp = path.with_name(f".{path.name}.tmp")
    try:
        savemat(tmp, {"A": g.A, "B": g.B, "C": g.C, "D": g.D, "ts": 0.0 if g.ts is None else g.ts,
                      "inputs": cell(g.inputs), "outputs": cell(g.outputs), "method": g.method,
                      "domain": exported["domain"], "spec": exported["spec"]}, format="5", oned_as="column")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def generate_code(spec, lang: str, out, name: str | None = None, **kwargs) -> list[Path]:
    """Write the deployable detector of ``fdi monitor`` as C99 or Python code (``fdi codegen``).

    Parameters
    ----------
    spec : str, pathlib.Path, dict or Spec
        Anything :func:`load_spec` accepts.
    lang : {"c", "python"}
    out : str or pathlib.Path
        The folder for the generated files.
    name : str, optional
        Identifier in file and symbol names (default: the spec name).
    **kwargs
        ``method``, ``options``, ``offsets``, ``threshold``, ``runs``, ``seed`` as for ``fdi monitor``.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Examples
    --------
    >>> import tempfile, fdi_cli.api as fdi
    >>> [p.name for p in fdi.generate_code("dc_motor", "c", tempfile.mkdtemp())]
    ['fdi_dc_motor.h', 'fdi_dc_motor.c']
    """
    from fdi_cli.codegen import check_out_dir, deployable, sources, write_sources

    out = check_out_dir(Path(out))
    dep = deployable(load_spec(spec), name=name, **kwargs)
    return write_sources(sources(dep, lang), out)


def _label(text: str, fallback: str) -> str:
    """A spec name from a python-control signal label (``u[0]`` → ``u0``)."""
    name = re.sub(r"\W", "", str(text), flags=re.ASCII)
    return name if name and not name[0].isdigit() else fallback


def plant_from_control(sys, *, faults=(), disturbances=(), ts: float | None = None, name: str = "plant",
                       **sections) -> dict:
    """A spec dict from a python-control ``StateSpace`` or ``TransferFunction``.

    The system's inputs are the known inputs u, except the columns that ``faults`` and ``disturbances``
    claim; its outputs are the measurements y.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        The plant (a transfer function is realised by ``control.ss``). ``dt = 0`` is continuous time,
        ``dt > 0`` discrete with ts = dt.
    faults : sequence
        Each item is an input name (an actuator fault on it), an output name (a sensor fault), an
        integer (that input column of ``sys`` is a process fault), or a spec fault dict; a dict with
        ``"input": index`` takes that column as the fault's B, D.
    disturbances : sequence
        Each item an integer (that input column is a disturbance) or a spec disturbance dict, with
        ``"input": index`` for a column of ``sys`` (e.g. ``{"input": 1, "bound": {"l2": 1.0}}``).
    ts : float, optional
        Sampling time of a continuous plant (used to discretise and to simulate).
    name : str
        The spec's name.
    **sections
        Further top-level spec sections (``design``, ``evaluation``, ``simulation``, ``requirements``…).

    Returns
    -------
    dict
        A spec for :func:`load_spec` / :func:`design`.

    Examples
    --------
    >>> import control, fdi_cli.api as fdi
    >>> spec = fdi.plant_from_control(control.tf([1.0], [1.0, 1.0]), faults=["y0"], ts=0.1)
    >>> spec["faults"]
    [{'name': 'f_y0', 'kind': 'sensor', 'output': 'y0'}]
    """
    import control

    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if not isinstance(sys, control.StateSpace):
        raise SpecError("plant", f"expected a control.StateSpace or control.TransferFunction, got {type(sys).__name__}")
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    n, k = B.shape
    labels = [_label(x, f"u{i}") for i, x in enumerate(sys.input_labels)]
    outputs = [_label(x, f"y{i}") for i, x in enumerate(sys.output_labels)]
    states = [_label(x, f"x{i}") for i, x in enumerate(sys.state_labels)]
    claimed: dict[int, str] = {}

    def column(item, what: str, i: int):
        col = item if isinstance(item, int) else item.get("input")
        if not isinstance(col, int) or not 0 <= col < k:
            raise SpecError(f"{what}[{i}]", f"input column {col!r} is not one of the system's {k} inputs")
        if col in claimed:
            raise SpecError(f"{what}[{i}]", f"input column {col} is already the {claimed[col]}")
        claimed[col] = f"{what}[{i}]"
        return col

    fault_items, dist_items = [], []
    for i, f in enumerate(faults):
        if isinstance(f, str):
            if f in outputs:
                fault_items.append({"name": f"f_{f}", "kind": "sensor", "output": f})
            else:
                fault_items.append((f, i))
        elif isinstance(f, int) or (isinstance(f, dict) and isinstance(f.get("input"), int)):
            col = column(f, "faults", i)
            extra = {} if isinstance(f, int) else {kk: v for kk, v in f.items() if kk != "input"}
            fault_items.append({"name": f"f{col}", "kind": "process", "B": B[:, [col]].tolist(),
                                "D": D[:, [col]].tolist(), **extra})
        else:
            fault_items.append(dict(f))
    for i, d in enumerate(disturbances):
        if isinstance(d, int) or (isinstance(d, dict) and isinstance(d.get("input"), int)):
            col = column(d, "disturbances", i)
            extra = {} if isinstance(d, int) else {kk: v for kk, v in d.items() if kk != "input"}
            dist_items.append({"name": f"d{col}", "B": B[:, [col]].tolist(), "D": D[:, [col]].tolist(), **extra})
        else:
            dist_items.append(dict(d))
    known = [j for j in range(k) if j not in claimed]
    inputs = [labels[j] for j in known]
    for i, item in enumerate(fault_items):  # actuator faults name a known input
        if isinstance(item, tuple):
            f, _ = item
            if f not in inputs:
                raise SpecError(f"faults[{i}]", f"{f!r} is neither a known input ({', '.join(inputs) or 'none'}) "
                                f"nor an output ({', '.join(outputs)}) of the system")
            fault_items[i] = {"name": f"f_{f}", "kind": "actuator", "input": f}
    plant = {"domain": "continuous" if sys.isctime() else "discrete", "states": states, "inputs": inputs,
             "outputs": outputs, "A": A.tolist(), "C": C.tolist()}
    if known:
        plant["B"] = B[:, known].tolist()
        plant["D"] = D[:, known].tolist()
    if sys.isdtime(strict=True):
        plant["ts"] = float(sys.dt) if sys.dt is not True else ts
    elif ts is not None:
        plant["ts"] = float(ts)
    if plant.get("ts") is None:
        plant.pop("ts", None)
    spec = {"fdi": 1, "name": name, "plant": plant, "disturbances": dist_items, "faults": fault_items}
    spec.update(sections)
    return spec
