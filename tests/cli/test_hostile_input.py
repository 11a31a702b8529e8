"""Hostile input is refused cleanly (issue #18): exit code 2, a message naming the file, line and YAML
path (or the ``-o`` override, or the CSV row), no traceback and never "internal error".

The corpus is generated here (the one-defect files of tests/malformed/ cover ordinary mistakes; these are
YAML features, tags, aliases, nesting, sizes, numbers, expressions, option shapes and CSV encodings).
A case is ``(yaml text, expected path)``; a line of the text marked ``# <-`` is the line the message must
name. Most cases go through :func:`fdi_cli.spec.load_spec` in-process; a sample of them, the option cases
and the CSV cases also through the command line (click's CliRunner). Two subprocess tests bound the
memory and time of an alias bomb and of ``/dev/zero``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from fdi_cli.cli import main
from fdi_cli.errors import SpecError
from fdi_cli.spec import load_spec
from fdi_cli.spec.yamlio import MAX_ALIASES, MAX_FILE_BYTES

ROOT = Path(__file__).resolve().parents[2]
MARK = "# <-"

BASE = """\
fdi: 1
name: hostile
plant:
  domain: continuous
  ts: 0.1
  A: [[-1.0, 0.0], [0.0, -2.0]]
  B: [[1.0], [0.0]]
  C: [[1.0, 0.0], [0.0, 1.0]]
faults:
  - name: f1
    kind: sensor
    output: y1
"""

NONLINEAR = """\
fdi: 1
name: nl
plant:
  domain: continuous
  ts: 0.1
  states: [x1]
  inputs: [u]
  outputs: [y]
  A: [[-1.0]]
  B: [[1.0]]
  C: [[1.0]]
  nonlinear:
    parameters: {{a: 2.0, b: 0.0}}
    definitions:
      k: '{definition}'
    dynamics:
      x1: '{dynamics}'
    outputs:
      y: 'x1'
faults:
  - {{name: f1, kind: sensor, output: y}}
"""


def base(replace: dict | None = None, append: str = "") -> str:
    """BASE with whole lines replaced (``{"  A: ...": "  A: ... # <-"}``) and text appended."""
    text = BASE
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    return text + textwrap.dedent(append)


def at(key: str, value: str) -> str:
    """BASE with the plant line ``key`` given ``value`` (marked; added after ts if BASE has no such line)."""
    line = next((ln for ln in BASE.splitlines() if ln.startswith(f"  {key}:")), None)
    if line is None:
        return base({"  ts: 0.1": f"  ts: 0.1\n  {key}: {value}  {MARK}"})
    return base({line: f"  {key}: {value}  {MARK}"})


def expr(dynamics: str = "-x1 + u", definition: str = "a*x1", mark: str | None = "dynamics") -> str:
    q = {k: v.replace("'", "''") for k, v in (("dynamics", dynamics), ("definition", definition))}
    text = NONLINEAR.format(**q)
    key = {"dynamics": "x1:", "definitions": "k:", None: None}[mark]
    return "\n".join(ln + f"  {MARK}" if key and ln.strip().startswith(key) and "'" in ln else ln
                     for ln in text.splitlines()) + "\n"


CASES: dict[str, tuple[str, str]] = {}

# ---- tags: only the core schema, on every kind of node ---------------------------------------------
BAD_TAGS = ["!!python/object:os.system", "!!python/object/apply:os.system", "!!python/name:os.system",
            "!!python/module:os", "!!python/object/new:dict", "!!python/tuple", "!foo", "!<tag:evil.org,2002:x>",
            "!!binary", "!!set", "!!omap", "!!pairs", "!!timestamp", "!!merge", "!!value", "!local:tag"]
for i, tag in enumerate(BAD_TAGS):
    CASES[f"tag-scalar-{i}"] = (at("ts", f"{tag} 0.1"), "plant.ts")
    CASES[f"tag-sequence-{i}"] = (at("A", f"{tag} [[-1.0, 0.0], [0.0, -2.0]]"), "plant.A")
    CASES[f"tag-mapping-{i}"] = (base({"faults:\n  - name: f1": f"faults:\n  - {tag} {{name: f1, kind: sensor, "
                                       f"output: y1}}  {MARK}\n  - name: f2"}), "faults[0]")
    CASES[f"tag-key-{i}"] = (base({"  ts: 0.1": f"  {tag} ts: 0.1  {MARK}"}), "plant")
CASES["tag-map-on-sequence"] = (at("A", "!!map [[-1.0, 0.0], [0.0, -2.0]]"), "plant.A")
CASES["tag-seq-on-mapping"] = (base({"plant:\n  domain": f"plant: !!seq  {MARK}\n  domain"}), "plant")
CASES["tag-str-on-sequence"] = (at("B", "!!str [[1.0], [0.0]]"), "plant.B")
CASES["tag-int-on-mapping"] = (base({"faults:\n  - name: f1": f"faults:\n  - !!int {{name: f1}}  {MARK}\n  - name: f0"}),
                               "faults[0]")
CASES["tag-top-level"] = ("!!python/object:os.system  # <-\nfdi: 1\n", "")
CASES["tag-inside-list"] = (at("A", "[[-1.0, !!python/float 0.0], [0.0, -2.0]]"), "plant.A[0][1]")

# ---- core tags that do not fit their value -------------------------------------------------------
for i, (key, value, where) in enumerate([
        ("ts", "!!float abc", "plant.ts"), ("ts", "!!float ''", "plant.ts"), ("ts", "!!int 0.1", "plant.ts"),
        ("ts", "!!int abc", "plant.ts"), ("ts", "!!bool maybe", "plant.ts"), ("ts", "!!null 0.1", "plant.ts"),
        ("A", "[[!!float x, 0.0], [0.0, -2.0]]", "plant.A[0][0]"), ("A", "[[!!int 1e5, 0], [0, 1]]", "plant.A[0][0]")]):
    CASES[f"core-tag-mismatch-{i}"] = (at(key, value), where)

# ---- merge keys, aliases, anchors ------------------------------------------------------------------
CASES["merge-key-plant"] = (base({"  domain: continuous": "  domain: continuous\n  <<: {ts: 0.2}  " + MARK}), "plant")
CASES["merge-key-alias"] = (base({"  ts: 0.1": "  ts: 0.1\n  x0: &x [0.0, 0.0]\n  <<: *x  " + MARK}), "plant")
CASES["merge-key-fault"] = (base({"    kind: sensor": "    <<: {kind: sensor}  " + MARK}), "faults[0]")
CASES["merge-key-list"] = (base({"    output: y1": "    output: y1\n    <<: [{a: 1}, {b: 2}]  " + MARK}), "faults[0]")
CASES["alias-recursive-sequence"] = (at("A", "&a [[-1.0, 0.0], *a]"), "plant.A[1]")
CASES["alias-recursive-mapping"] = (base({"plant:\n  domain: continuous": f"plant: &p\n  self: *p  {MARK}\n  "
                                          "domain: continuous"}), "plant.self")
CASES["alias-recursive-nested"] = (at("A", "&a [[-1.0, [*a]], [0.0, -2.0]]"), "plant.A[0][1][0]")
CASES["alias-undefined"] = (at("A", "*nothing"), "plant.A")
CASES["alias-as-key"] = (base({"  ts: 0.1": f"  ts: &k 0.1\n  *k : 1  {MARK}"}), "plant")
CASES["anchor-on-key"] = (base({"  ts: 0.1": f"  &k ts: 0.1  {MARK}"}), "plant")
CASES["collection-key-flow"] = (base({"  ts: 0.1": f"  ts: 0.1\n  ? [a, b]  {MARK}\n  : 1"}), "plant")
CASES["collection-key-map"] = (base({"  ts: 0.1": "  ts: 0.1\n  {a: 1}: 2  " + MARK}), "plant")
CASES["duplicate-key"] = (base({"  ts: 0.1": "  ts: 0.1\n  ts: 0.2  " + MARK}), "plant.ts")
CASES["too-many-aliases"] = (base({"  ts: 0.1": "  ts: &t 0.1\n  x0: [" + ", ".join(["*t"] * (MAX_ALIASES + 1))
                                   + "]  " + MARK}), "plant.x0")


def laughs(levels: int, width: int, where: str = "plant") -> str:
    lines = [f"  l0: &l0 [{', '.join(['1.0'] * width)}]"]
    lines += [f"  l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]" for k in range(1, levels + 1)]
    return base({"  ts: 0.1": "  ts: 0.1\n" + "\n".join(lines)})


for levels, width in [(9, 9), (10, 10), (7, 20), (6, 30), (20, 3)]:
    CASES[f"alias-bomb-{levels}x{width}"] = (laughs(levels, width), "plant")
CASES["alias-bomb-in-options"] = (base(append="""\
    design:
      method: fdf
      options:
        V: &v0 [[1.0, 0.0], [0.0, 1.0]]
        a1: &a1 [*v0, *v0, *v0, *v0, *v0, *v0, *v0, *v0, *v0, *v0]
        a2: &a2 [*a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1]
        a3: &a3 [*a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2]
        a4: &a4 [*a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3]
        a5: &a5 [*a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4]
        a6: &a6 [*a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5]
        a7: &a7 [*a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6]
    """), "design.options")

# ---- nesting depth ---------------------------------------------------------------------------------
for depth in (65, 200, 5000):  # beyond 1000 nested lists libyaml itself stops (a syntax error at the line)
    CASES[f"deep-list-{depth}"] = (at("x0", "[" * depth + "0.0" + "]" * depth), "plant.x0" if depth < 1000 else "")
    CASES[f"deep-map-{depth}"] = (at("x0", "{a: " * depth + "0" + "}" * depth), "plant.x0")
CASES["deep-block-maps"] = (base({"  ts: 0.1": "  ts: 0.1\n  x0:\n" + "".join(
    "  " * (k + 2) + f"k{k}:\n" for k in range(80)) + "  " * 82 + "v: 1"}), "plant.x0")
CASES["deep-mixed"] = (at("x0", "[{a: " * 40 + "0" + "}]" * 40), "plant.x0")

# ---- documents and encodings (the bytes cases are written as bytes) ---------------------------------
CASES["two-documents"] = (BASE + "---  # <-\nfdi: 1\n", "")
CASES["empty-document-stream"] = ("---\n...\n", "")
CASES["control-character"] = (base({"name: hostile": "name: host\x07ile  " + MARK}), "")
BYTES_CASES = {
    "latin-1": (BASE.replace("hostile", "hôstile").encode("latin-1"), 2),
    "utf-16": (BASE.encode("utf-16"), 1),
    "binary-garbage": (bytes(range(256)) * 40, 2),
    "nul-bytes": (b"fdi: 1\nname: x\x00y\n", None),
    "gzip-magic": (b"\x1f\x8b\x08\x00" + bytes(200), 1),
}

# ---- numbers that overflow in products, huge literals ------------------------------------------------
for i, (key, value, where) in enumerate([
        ("A", "[[1e308, 0.0], [0.0, -2.0]]", "plant.A[0][0]"), ("A", "[[-1.0, 1e151], [0.0, -2.0]]", "plant.A[0][1]"),
        ("A", "[[-1.0, 0.0], [0.0, -1.0e+200]]", "plant.A[1][1]"), ("B", "[[1e300], [0.0]]", "plant.B[0][0]"),
        ("C", "[[1.0, 0.0], [0.0, 1e160]]", "plant.C[1][1]"), ("ts", "1.0e+300", "plant.ts"),
        ("ts", "1" * 400, "plant.ts"), ("ts", "1" * 5000, "plant.ts"), ("A", f"[[{'9' * 200}, 0], [0, 1]]", "plant.A[0][0]"),
        ("ts", "'1e999'", "plant.ts"), ("x0", "[.inf, 0.0]", "plant.x0[0]"), ("x0", "[0.0, -.inf]", "plant.x0[1]"),
        ("x0", "[.nan, 0.0]", "plant.x0[0]"), ("x0", "[1e200, 0.0]", "plant.x0[0]")]):
    CASES[f"number-{i}"] = (at(key, value), where)
for i, cov in enumerate(["[[1e308]]", "[[1e200]]", "[[-1e155]]"]):
    CASES[f"covariance-{i}"] = (base(append=f"""\
        noise:
          process:
            B: [[1.0], [0.0]]
            covariance: {cov}  {MARK}
        """), "noise.process.covariance[0][0]")
CASES["covariance-measurement"] = (base(append=f"""\
    noise:
      measurement:
        covariance: [[1e308, 0.0], [0.0, 1.0]]  {MARK}
    """), "noise.measurement.covariance[0][0]")
CASES["parameter-huge"] = (expr(mark=None).replace("{a: 2.0, b: 0.0}", "{a: 1e300, b: 0.0}  " + MARK), "plant.nonlinear.parameters.a")

# ---- sizes that come from the user ---------------------------------------------------------------------
SIM = """\
    simulation:
      duration: 10.0
      runs: {runs}
      scenarios:
        - {{name: s1, fault: f1, start: 1.0, magnitude: 1.0}}
"""
for i, (runs, where) in enumerate([("1e12  # <-", "simulation.runs"), ("100001  # <-", "simulation.runs"),
                                   ("1000000000  # <-", "simulation.runs")]):
    CASES[f"runs-{i}"] = (base(append=SIM.format(runs=runs)), where)
CASES["runs-memory"] = (base(append=SIM.format(runs="100000  " + MARK).replace("duration: 10.0", "duration: 10000.0")),
                        "simulation.runs")
CASES["samples"] = (base(append=SIM.format(runs="10").replace("duration: 10.0", f"duration: 1.0e+7  {MARK}")),
                    "simulation.duration")
CASES["threshold-runs"] = (base(append=SIM.format(runs="10") + f"""\
    evaluation:
      threshold:
        method: simulation
        runs: 1000000000  {MARK}
    """), "evaluation.threshold.runs")
CASES["threshold-runs-memory"] = (base(append=SIM.format(runs="10").replace("duration: 10.0", "duration: 10000.0") + f"""\
    evaluation:
      threshold:
        method: simulation
        runs: 100000  {MARK}
    """), "evaluation.threshold.runs")
CASES["scenarios"] = (base(append="simulation:\n  duration: 10.0\n  scenarios:\n" + "".join(
    f"    - {{name: s{k}, fault: f1, start: 1.0, magnitude: 1.0}}" + ("  " + MARK if k == 0 else "") + "\n"
    for k in range(101))), "simulation.scenarios")
CASES["substeps"] = (expr(mark=None) + f"""\
simulation:
  duration: 1.0
  plant: nonlinear
  nonlinear:
    substeps: 1000000000  {MARK}
""", "simulation.nonlinear.substeps")
CASES["states-names"] = (at("states", "[" + ", ".join(f"x{k}" for k in range(501)) + "]"), "plant.states")
CASES["states-matrix"] = (at("A", "[" + ", ".join("[" + ", ".join("-1.0" if j == k else "0" for j in range(501)) + "]"
                                                  for k in range(501)) + "]")
                          .replace("  B: [[1.0], [0.0]]", "  B: [" + ", ".join(["1.0"] * 501) + "]")
                          .replace("  C: [[1.0, 0.0], [0.0, 1.0]]", "  C: [[" + ", ".join(["1.0"] * 501) + "]]"),
                          "plant.A")
CASES["inputs-names"] = (at("inputs", "[" + ", ".join(f"u{k}" for k in range(201)) + "]"), "plant.inputs")
CASES["outputs-names"] = (at("outputs", "[" + ", ".join(f"y{k}" for k in range(201)) + "]"), "plant.outputs")
CASES["faults-count"] = (base({"faults:\n": "faults:\n" + "".join(
    f"  - {{name: g{k}, kind: sensor, output: y1}}" + ("  " + MARK if k == 0 else "") + "\n" for k in range(201))}),
    "faults")
CASES["disturbance-channels"] = (base(append=f"disturbances:\n  - name: d  {MARK}\n    B: [" + ", ".join(
    "[" + ", ".join(["0.0"] * 201) + "]" for _ in range(2)) + "]\n"), "disturbances")
CASES["tf-degree"] = ("""\
fdi: 1
name: tf
plant:
  domain: continuous
  ts: 0.1
  tf:
    num: [[[1.0]]]
    den: [""" + ", ".join(["1.0"] * 602) + f"""]  {MARK}
faults:
  - {{name: f1, kind: sensor, output: y1}}
""", "plant.tf.den")
CASES["box-parameters"] = (base(append="uncertainty:\n  parametric:\n    parameters:\n" + "".join(
    f"      - {{name: p{k}, lower: -1.0, upper: 1.0, A: [[0.1, 0.0], [0.0, 0.0]]}}" + ("  " + MARK if k == 0 else "")
    + "\n" for k in range(30))),
    "uncertainty.parametric.parameters")
CASES["box-parameters-13"] = (base(append="uncertainty:\n  parametric:\n    parameters:\n" + "".join(
    f"      - {{name: p{k}, lower: -1.0, upper: 1.0, A: [[0.1, 0.0], [0.0, 0.0]]}}" + ("  " + MARK if k == 0 else "")
    + "\n" for k in range(13))),
    "uncertainty.parametric.parameters")

# ---- expressions ----------------------------------------------------------------------------------
EXPRESSIONS = {
    "bool-true": "True", "bool-false": "x1 + False", "none": "None", "sqrt-two-args": "sqrt(x1, u)",
    "sin-no-args": "sin()", "arctan2-one-arg": "arctan2(x1)", "minimum-three": "minimum(x1, u, 1)",
    "div-zero": "x1/0", "div-zero-float": "u/0.0", "div-zero-params": "x1/(a - 2)", "div-zero-b": "1/b",
    "div-zero-chain": "x1*u/2/b", "huge-int": "x1 + " + "9" * 400, "huge-int-5000": "1" * 5000,
    "float-overflow": "1e999*x1", "big-literal": "1e200*x1", "pow-overflow": "x1 + 10.0**400",
    "log-zero": "x1 + log(b)", "sqrt-negative": "sqrt(-a) + x1", "exp-overflow": "exp(1000) + x1",
    "param-product-overflow": "(10.0**100)*(10.0**100)*x1", "attribute": "x1.real", "subscript": "x1[0]",
    "text": "'abc' + x1", "lambda": "(lambda: 1)()", "keyword-arg": "sqrt(x=x1)", "import": "__import__('os')",
    "dunder": "__class__", "unknown-name": "x1 + zz", "function-uncalled": "sqrt + x1", "call-variable": "x1(2)",
    "call-unknown": "eval(x1)", "complex": "1j*x1", "modulo": "x1 % 2", "floor-div": "x1 // 2",
    "comparison": "x1 < 1", "conditional": "x1 if u else 1", "bitwise": "x1 ^ 2", "matmul": "x1 @ u",
    "empty": "", "blank": "   ", "unbalanced-open": "(x1 + u", "unbalanced-close": "x1 + u)",
    "trailing-op": "x1 +", "double-op": "x1 * * u", "comma": "x1, u", "number-name": "2x1",
    "deep-parens": "(" * 70 + "x1" + ")" * 70, "deep-unary": "-" * 200 + "x1", "deep-pow": "2**" * 70 + "x1",
    "deep-calls": "sin(" * 70 + "x1" + ")" * 70, "deep-unary-100k": "-" * 100_000 + "x1",
    "long": " + ".join(["x1"] * 70_000), "statement": "import os", "assignment": "x1 = 2", "set": "{x1}",
    "walrus": "(y := 2)", "starred": "sqrt(*x1)", "slice": "x1[1:2]", "semicolon": "x1; u",
}
for name, text in EXPRESSIONS.items():
    CASES[f"expr-{name}"] = (expr(text), "plant.nonlinear.dynamics.x1")
for name in ("div-zero-params", "sqrt-two-args", "unknown-name", "bool-true"):
    CASES[f"expr-definition-{name}"] = (expr(definition=EXPRESSIONS[name], mark="definitions"),
                                         "plant.nonlinear.definitions.k")


def _write(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return path


def _marked_line(text) -> int | None:
    if isinstance(text, bytes):
        return None
    for i, line in enumerate(text.splitlines(), 1):
        if line.rstrip().endswith(MARK):
            return i
    return None


def _check_message(msg: str, path: Path, where: str, line: int | None):
    assert "Traceback" not in msg and "internal error" not in msg, msg
    assert str(path) in msg, msg
    if line is not None:
        assert f"{path}:{line}:" in msg, f"expected line {line}: {msg}"
    shown = where or "<root>"
    assert f": {shown}" in msg, f"expected the path {shown!r}: {msg}"


def test_corpus_is_large():
    n = len(CASES) + len(BYTES_CASES) + len(OPTION_CASES) + len(OVERRIDE_CASES) + len(CSV_CASES) + 2
    assert n >= 150, n


@pytest.mark.parametrize("case", sorted(CASES), ids=sorted(CASES))
def test_loader_refuses(case, tmp_path):
    text, where = CASES[case]
    path = _write(tmp_path, text)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    exc = info.value
    assert exc.exit_code == 2
    assert exc.path == where or exc.path.startswith((where + ".", where + "[")) or not where and exc.path == "", \
        f"{case}: path {exc.path!r}, expected {where!r}: {exc}"
    _check_message(str(exc), path, where if exc.path == where else exc.path, _marked_line(text))


@pytest.mark.parametrize("case", sorted(BYTES_CASES), ids=sorted(BYTES_CASES))
def test_loader_refuses_bytes(case, tmp_path):
    data, line = BYTES_CASES[case]
    path = _write(tmp_path, data)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.exit_code == 2
    if line is not None:
        assert info.value.line == line, str(info.value)
    _check_message(str(info.value), path, info.value.path, None)


def test_oversized_file_is_refused_before_reading(tmp_path):
    path = tmp_path / "big.yaml"
    with open(path, "wb") as fh:
        fh.write(BASE.encode())
        fh.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(SpecError, match="at most 10 MB") as info:
        load_spec(path)
    assert info.value.exit_code == 2


def test_core_schema_and_plain_yaml_still_read(tmp_path):
    """What is allowed: core tags, anchors and aliases within the limits, dates as text, a BOM."""
    text = base({"  ts: 0.1": "  ts: !!float 0.1", "  B: [[1.0], [0.0]]": "  B: &b [[1.0], [0.0]]"},
                append="description: !!str 2024-01-01\nsource: &s x\nreport: !!map {formats: !!seq [json]}\n")
    spec = load_spec(_write(tmp_path, "\ufeff" + text))
    assert spec.plant.ts == 0.1 and spec.description == "2024-01-01" and spec.report["formats"] == ["json"]


def test_long_expression_is_linear(tmp_path):
    """The check of an expression is about linear in its length (the old one was quadratic): 20× the terms cost
    less than 100× the time (measured about 30×; a quadratic check costs 400×). A ratio of two timings in the
    same process, so machine load does not decide it; the best of three timings each."""
    load_spec(_write(tmp_path, expr(), "warm.yaml"))  # imports and first-use costs are not the check's

    def cost(n: int) -> float:
        path = _write(tmp_path, expr(" + ".join(f"{k % 7 + 1}*x1" for k in range(n))), f"terms{n}.yaml")
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            spec = load_spec(path)
            best = min(best, time.perf_counter() - t0)
        assert spec.nonlinear is not None
        return best

    small, large = cost(1_000), cost(20_000)
    assert large < 100 * small, f"20000 terms {large:.3f} s, 1000 terms {small:.3f} s"


# ---- the command line ---------------------------------------------------------------------------------
CLI_SAMPLE = ["tag-scalar-0", "tag-sequence-0", "tag-mapping-0", "tag-key-0", "core-tag-mismatch-0",
              "merge-key-plant", "alias-recursive-sequence", "alias-bomb-10x10", "deep-list-5000", "number-0",
              "expr-sqrt-two-args", "expr-div-zero", "expr-deep-unary-100k", "runs-0", "states-names"]


def _cli(args):
    res = CliRunner().invoke(main, args, catch_exceptions=False)
    return res.exit_code, res.output


@pytest.mark.parametrize("case", CLI_SAMPLE)
def test_cli_validate_refuses(case, tmp_path):
    text, where = CASES[case]
    path = _write(tmp_path, text)
    code, out = _cli(["validate", str(path)])
    assert code == 2, out
    assert len(out.strip().splitlines()) <= 3, out
    assert out.startswith("fdi: error: "), out
    _check_message(out, path, where, _marked_line(text))


def test_cli_validate_dev_zero():
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    code, out = _cli(["validate", "/dev/zero"])
    assert code == 2 and "at most 10 MB" in out and "internal error" not in out, out


# ---- option shapes: found while designing, reported at the option ----------------------------------------
DESIGN = """\
    design:
      method: {method}
      options:
        {option}  # <-
    """
OPTION_CASES = {
    "fdf-poles-count": ("fdf", "poles: [-1.0]", "design.options.poles"),
    "fdf-poles-three": ("fdf", "poles: [-1.0, -2.0, -3.0]", "design.options.poles"),
    "fdf-L-shape": ("fdf", "L: [[1.0, 0.0, 0.0]]", "design.options.L"),
    "fdf-L-column": ("fdf", "L: [1.0, 2.0, 3.0]", "design.options.L"),
    "fdf-V-columns": ("fdf", "V: [[1.0, 0.0, 0.0]]", "design.options.V"),
    "parity-order": ("parity", "order: 100000", "design.options.order"),
    "parity-order-huge": ("parity", "order: 1e12", "design.options.order"),
    "h2-points": ("h2_observer", "points: 1000000000", "design.options.points"),
    "do-poles-count": ("do", "poles: [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0]", "design.options.poles"),
    "fdf-poles-tagged": ("fdf", "poles: !!python/object:os.system [-1.0]", "design.options.poles"),
    "fdf-poles-bomb": ("fdf", "poles: [1e308, -1.0]", "design.options.poles[0]"),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES), ids=sorted(OPTION_CASES))
def test_design_option_shapes(case, tmp_path):
    method, option, where = OPTION_CASES[case]
    text = base(append=DESIGN.format(method=method, option=option))
    path = _write(tmp_path, text)
    code, out = _cli(["design", str(path), "--out", str(tmp_path / "out")])
    assert code == 2, out
    _check_message(out, path, where, _marked_line(text))
    assert not (tmp_path / "out").exists()


OVERRIDE_CASES = {
    "poles": ("fdf", "poles=[-1.0]", "-o poles: expected n = 2 values, got 1"),
    "L": ("fdf", "L=[[1.0, 2.0, 3.0]]", "-o L: expected a 2x2"),
    "order": ("parity", "order=100000", "-o order: expected at most"),
    "unknown": ("fdf", "polez=[-1.0]", "-o polez: unknown key"),
    "tag": ("fdf", "poles=!!python/object:os.system [1]", "-o poles: cannot read value"),
    "entry": ("fdf", "poles=[-1.0, abc]", "-o poles[1]:"),
}


@pytest.mark.parametrize("case", sorted(OVERRIDE_CASES), ids=sorted(OVERRIDE_CASES))
def test_override_errors_name_the_command_line(case, tmp_path):
    method, override, expected = OVERRIDE_CASES[case]
    path = _write(tmp_path, base(append=DESIGN.format(method=method, option="{}").replace("  # <-", "")))
    code, out = _cli(["design", str(path), "-o", override, "--out", str(tmp_path / "out")])
    assert code == 2, out
    assert f"fdi: error: {expected}" in out, out
    assert str(path) not in out and "internal error" not in out and "Traceback" not in out, out


def test_runs_override_is_bounded(tmp_path):
    code, out = _cli(["design", "dc_motor", "--runs", "1000000000", "--out", str(tmp_path / "out")])
    assert code == 2 and "at most 100000" in out, out


# ---- CSV measurements for `fdi monitor --data` ----------------------------------------------------------
CSV_HEAD = "time,u_Iref,y_Umeas\n"
CSV_OK = CSV_HEAD + "".join(f"{k * 0.01:.2f},0.0,0.0\n" for k in range(5))
CSV_CASES = {
    "latin-1": (CSV_OK.replace("0.02,0.0", "0.02,0.0\xe9").encode("latin-1"), "row 4", "not a UTF-8 text CSV"),
    "utf-16": (CSV_OK.encode("utf-16"), "row 1", "not a UTF-8 text CSV"),
    "binary": (bytes(range(256)) * 8, "row 1", "not a UTF-8 text CSV"),
    "nul": (CSV_OK.replace("0.02", "0.0\x002").encode(), "row 4", "NUL bytes"),
    "long-field": ((CSV_HEAD + "0.0,0.0," + "1" * 200_000 + "\n").encode(), "row 2", "field limit"),
    "long-line": ((CSV_HEAD + "0.0," * 400_000 + "\n").encode(), "row 2", "a line longer than"),
    "no-newlines": (b"time,u_Iref,y_Umeas," + b"0" * 1_100_000, "row 1", "a line longer than"),
    "huge-number": ((CSV_HEAD + "0.0,1e999,0.0\n").encode(), "row 2, column u_Iref", "not a finite number"),
}


@pytest.mark.parametrize("case", sorted(CSV_CASES), ids=sorted(CSV_CASES))
def test_monitor_refuses_csv(case, tmp_path):
    data, where, what = CSV_CASES[case]
    csv_path = _write(tmp_path, data, "data.csv")
    code, out = _cli(["monitor", "dc_motor", "--data", str(csv_path), "--threshold", "1.0",
                      "--out", str(tmp_path / "out.csv")])
    assert code == 2, out
    assert f"{csv_path}:" in out and where in out and what in out, out
    assert "internal error" not in out and "Traceback" not in out, out


def test_monitor_accepts_a_byte_order_mark(tmp_path):
    csv_path = _write(tmp_path, ("\ufeff" + CSV_OK).encode("utf-8"), "data.csv")
    code, out = _cli(["monitor", "dc_motor", "--data", str(csv_path), "--threshold", "1.0",
                      "--out", str(tmp_path / "out.csv"), "--json"])
    assert code == 0, out


# ---- memory and time of hostile documents (subprocess: maxrss is per process) ---------------------------
PROBE = """
import resource, sys, time
t0 = time.perf_counter()
from fdi_cli.errors import SpecError
from fdi_cli.spec import load_spec
try:
    load_spec(sys.argv[1])
    print("ACCEPTED")
except SpecError as exc:
    print("REFUSED", exc)
def peak_mb():
    # VmHWM: this process image's peak RSS. ru_maxrss would carry over the peak of the forking parent (Linux
    # keeps it across fork + exec), which is the size of the pytest process late in a full run
    try:
        with open("/proc/self/status") as fh:
            return next(int(l.split()[1]) for l in fh if l.startswith("VmHWM:")) / 1024
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(peak_mb(), time.perf_counter() - t0)
"""


@pytest.mark.parametrize("source", ["alias-bomb", "dev-zero"])
def test_hostile_document_is_cheap(source, tmp_path):
    if source == "dev-zero":
        if not os.path.exists("/dev/zero"):
            pytest.skip("no /dev/zero")
        target = "/dev/zero"
    else:
        target = str(_write(tmp_path, laughs(12, 10)))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", PROBE, target], capture_output=True, text=True, env=env,
                          timeout=60)
    out = proc.stdout.strip().splitlines()
    assert out and out[0].startswith("REFUSED"), proc.stdout + proc.stderr
    rss_mb, seconds = map(float, out[-1].split())
    assert rss_mb < 500 and seconds < 15, (rss_mb, seconds)


@pytest.mark.parametrize("args,where", [
    (["vehicle_lateral", "-m", "dos", "-o", "poles=[-1]"], "-o poles: expected 2 values"),
    (["vehicle_lateral", "-m", "gos", "-o", "poles=[-1, -2, -3]"], "-o poles: expected 2 values"),
])
def test_option_counts_from_the_command_line_are_usage_errors(args, where, tmp_path):
    res = CliRunner().invoke(main, ["design", *args, "--out", str(tmp_path / "r"), "--runs", "5"])
    assert res.exit_code == 2, res.output
    assert where in res.output and "Traceback" not in res.output and not (tmp_path / "r").exists()
