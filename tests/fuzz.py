"""A seeded generator of mutated specs and CSVs, and a runner that puts them through the command line
with time and memory caps (issue #18: no traceback, no internal error, no hang, exit codes by class).

:func:`mutations` yields ``(label, kind, payload)`` cases from a few valid base specs: tree mutations
(types, shapes, references, magnitudes, unknown and missing keys, expressions) applied to the parsed
spec, text mutations of its YAML (tags, aliases, anchors, merge keys, indentation, truncation, byte
order marks, invalid UTF-8, control characters, duplicate keys, huge literals) and CSV mutations for
``fdi monitor``. The same ``seed`` gives the same cases.

:func:`run_cases` runs them in this process, one after another, under ``signal.alarm`` time caps (the
caller runs it in a subprocess with an address-space limit), and returns one record per case:
command, exit code, seconds, whether the output had a traceback or "internal error".
Run as ``python tests/fuzz.py SEED COUNT WORKDIR`` it prints the records as JSON lines.
"""

from __future__ import annotations

import copy
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
import yaml

BASE_TANK = {
    "fdi": 1, "name": "tank",
    "plant": {"domain": "continuous", "ts": 0.1, "A": [[-1.0]], "B": [[1.0]], "C": [[1.0]]},
    "disturbances": [{"name": "d", "B": [0.1], "D": [0.0], "bound": {"l2": 1.0}}],
    "faults": [{"name": "sensor", "kind": "sensor", "output": "y1"}],
    "design": {"method": "fdf", "options": {"poles": [-5.0]}},
    "evaluation": {"function": "rms", "window": 2.0, "threshold": {"method": "norm"}},
    "simulation": {"duration": 5.0, "input": {"kind": "step", "value": [1.0]}, "runs": 5,
                   "scenarios": [{"name": "offset", "fault": "sensor", "shape": "step", "start": 2.0,
                                  "magnitude": 0.5}]},
    "requirements": {"far": 0.0, "fdr": 0.95},
}

BASE_TWO = {
    "fdi": 1, "name": "two",
    "plant": {"domain": "discrete", "ts": 0.05, "states": ["p", "v"], "inputs": ["u"], "outputs": ["yp", "yv"],
              "A": [[1.0, 0.05], [-0.1, 0.9]], "B": [[0.0], [0.05]], "C": [[1.0, 0.0], [0.0, 1.0]],
              "D": [[0.0], [0.0]]},
    "disturbances": [{"name": "w", "B": [[0.01], [0.02]], "D": [[0.0], [0.0]], "bound": {"peak": 0.5}}],
    "noise": {"measurement": {"covariance": [[1e-4, 0.0], [0.0, 1e-4]]}},
    "faults": [{"name": "act", "kind": "actuator", "input": "u"}, {"name": "s2", "kind": "sensor", "output": "yv"}],
    "design": {"method": "parity", "options": {"order": 2}},
    "evaluation": {"function": "peak", "window": 0.5, "threshold": {"method": "simulation", "far": 0.05, "runs": 20}},
    "simulation": {"duration": 3.0, "runs": 5, "seed": 2,
                   "scenarios": [{"name": "a", "fault": "act", "shape": "step", "start": 1.0, "magnitude": 1.0}]},
}

BASES = {"tank": BASE_TANK, "two": BASE_TWO}

#: values a tree mutation may put anywhere (types, magnitudes, shapes, references, expressions)
ODD_VALUES = [None, True, False, 0, -1, 1e300, -1e300, 1e-320, "nan", "inf", ".inf", "-.nan", "", "x", "y9",
              [], [[]], [[1.0, 2.0]], [1.0, [2.0]], {}, {"a": 1}, "1/0", "sqrt(-1)", "sin()", "exp(1e5)", "1e400",
              "9" * 400, "a" * 5000, [[1.0] * 40] * 40, 2 ** 70, -0.0, "\u202e", "é", "0x10"]

#: text mutations of a spec's YAML: (label, function text → text)
TEXT_MUTATIONS = [
    ("python tag on the root", lambda t: "!!python/object:os.system\n" + t),
    ("python tag on a list", lambda t: t.replace("A: [", "A: !!python/tuple [", 1)),
    ("python tag on a key", lambda t: t.replace("name:", "!!python/name:os.system name:", 1)),
    ("custom tag", lambda t: t.replace("ts:", "ts: !mytag", 1)),
    ("float tag on text", lambda t: t.replace("ts: ", "ts: !!float abc #", 1)),
    ("anchor and alias", lambda t: t.replace("plant:", "plant: &p", 1) + "extra: *p\n"),
    ("merge key", lambda t: "base: &b {x: 1}\n" + t.replace("plant:", "plant:\n  <<: *b", 1)),
    ("undefined alias", lambda t: t.replace("ts: ", "ts: *nowhere #", 1)),
    ("alias bomb", lambda t: "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi")) + t),
    ("duplicate key", lambda t: t + "name: again\n"),
    ("tab indentation", lambda t: t.replace("\n  ", "\n\t", 3)),
    ("truncated", lambda t: t[: len(t) // 2]),
    ("truncated inside a flow list", lambda t: t[: t.find("[[") + 5] if "[[" in t else t[:10]),
    ("byte order mark", lambda t: "\ufeff" + t),
    ("NUL byte", lambda t: t.replace("name:", "na\x00me:", 1)),
    ("control character", lambda t: t.replace("name:", "name:\x07", 1)),
    ("second document", lambda t: t + "---\nfdi: 1\n"),
    ("deep nesting", lambda t: t + "deep: " + "[" * 2000 + "]" * 2000 + "\n"),
    ("deep mapping", lambda t: t + "deep:\n" + "".join(" " * (2 * i + 2) + f"k{i}:\n" for i in range(300))),
    ("huge integer", lambda t: t.replace("ts: ", "ts: " + "7" * 5000 + " #", 1)),
    ("date", lambda t: t.replace("name: ", "name: 2024-01-01 #", 1)),
    ("empty", lambda t: ""),
    ("only a comment", lambda t: "# nothing\n"),
    ("a scalar", lambda t: "42\n"),
    ("a list", lambda t: "- 1\n- 2\n"),
    ("windows line ends", lambda t: t.replace("\n", "\r\n")),
    ("old mac line ends", lambda t: t.replace("\n", "\r")),
]

#: byte-level mutations (label, bytes → bytes)
BYTE_MUTATIONS = [
    ("latin-1 bytes", lambda b: b.replace(b"name:", b"name: \xe9\xff", 1)),
    ("utf-16", lambda b: b.decode("utf-8").encode("utf-16")),
    ("random binary", lambda b: bytes(np.random.default_rng(len(b)).integers(0, 256, 2000, dtype=np.uint8))),
]


def _paths(node, prefix=()):
    """Every path (tuple of keys/indices) into a parsed spec."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _set(tree, path, value):
    node = tree
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _delete(tree, path):
    node = tree
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


def _get(tree, path):
    node = tree
    for p in path:
        node = node[p]
    return node


def _tree_mutation(base: dict, rng: np.random.Generator):
    tree = copy.deepcopy(base)
    paths = [p for p in _paths(tree) if p]
    path = paths[rng.integers(len(paths))]
    op = rng.integers(6)
    where = ".".join(map(str, path))
    if op == 0:
        v = ODD_VALUES[rng.integers(len(ODD_VALUES))]
        _set(tree, path, copy.deepcopy(v))
        return f"{where} := {str(v)[:30]!r}", tree
    if op == 1:
        _delete(tree, path)
        return f"delete {where}", tree
    if op == 2:
        parent = _get(tree, path[:-1])
        if isinstance(parent, dict):
            parent[f"unknown_{rng.integers(100)}"] = 1
            return f"unknown key beside {where}", tree
        parent.append(copy.deepcopy(parent[-1]) if parent else 0)
        return f"append to {where}", tree
    v = _get(tree, path)
    if op == 3 and isinstance(v, list) and v:
        del v[rng.integers(len(v))]
        return f"drop an element of {where}", tree
    if op == 4 and isinstance(v, int | float) and not isinstance(v, bool):
        new = float(v) * float(rng.choice([-1.0, 0.0, 1e9, 1e-9, 1e200]))
        _set(tree, path, new)
        return f"{where} scaled to {new:g}", tree
    if op == 5 and isinstance(v, str):
        new = str(rng.choice([v + "_x", v.upper(), "", v * 50, "y99", "u7", "d(0)"]))
        _set(tree, path, new)
        return f"{where} renamed to {new[:30]!r}", tree
    _set(tree, path, copy.deepcopy(ODD_VALUES[rng.integers(len(ODD_VALUES))]))
    return f"{where} replaced", tree


def _csv_mutations(rng: np.random.Generator):
    """CSV files for ``fdi monitor tank`` (header time,u1,y1)."""
    good = "time,u1,y1\n" + "".join(f"{0.1 * k:.1f},1.0,{0.5 + 0.01 * k}\n" for k in range(60))
    yield "good", good.encode()
    yield "BOM", ("\ufeff" + good).encode()
    yield "latin-1", good.replace("y1", "y1\xe9").encode("latin-1")
    yield "binary", bytes(rng.integers(0, 256, 3000, dtype=np.uint8))
    yield "NUL", good.replace("1.0", "1\x000", 1).encode()
    yield "missing column", good.replace(",y1", "", 1).encode()
    yield "text value", good.replace("1.0", "abc", 1).encode()
    yield "nan value", good.replace("1.0", "nan", 1).encode()
    yield "huge field", ("time,u1,y1\n0," + "9" * 300000 + ",1\n").encode()
    yield "unsorted time", good.replace("0.5,", "9.5,", 1).encode()
    yield "empty", b""
    yield "header only", b"time,u1,y1\n"
    yield "ragged rows", (good + "7,8\n").encode()
    yield "semicolons", good.replace(",", ";").encode()


def mutations(seed: int, count: int):
    """``count`` cases: (label, kind, payload) with kind validate | design | check (payload: YAML bytes) or
    monitor (payload: CSV bytes, for the tank base spec)."""
    rng = np.random.default_rng(seed)
    out = []
    names = sorted(BASES)
    for i in range(count):
        base = BASES[names[i % len(names)]]
        text = yaml.safe_dump(base, sort_keys=False)
        r = rng.random()
        if r < 0.55:
            label, tree = _tree_mutation(base, rng)
            if rng.random() < 0.3:  # a second mutation on top
                more, tree = _tree_mutation(tree, rng)
                label += "; " + more
            payload = yaml.safe_dump(tree, sort_keys=False, allow_unicode=True).encode("utf-8")
        elif r < 0.85:
            label, fn = TEXT_MUTATIONS[rng.integers(len(TEXT_MUTATIONS))]
            payload = fn(text).encode("utf-8", "surrogatepass")
        else:
            label, fn = BYTE_MUTATIONS[rng.integers(len(BYTE_MUTATIONS))]
            payload = fn(text.encode("utf-8"))
        kind = ["validate", "validate", "check", "design"][rng.integers(4)]
        out.append((f"{names[i % len(names)]}: {label}", kind, payload))
    for label, data in _csv_mutations(rng):
        out.append((f"csv: {label}", "monitor", data))
    return out


#: time caps [s] per command (the issue's: validate 15 s, design 45 s)
TIME_CAP = {"validate": 15, "check": 15, "design": 45, "monitor": 45}


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def run_cases(cases, workdir: Path) -> list[dict]:
    """Run every case through the command line (click's runner, in this process) under a time cap."""
    from click.testing import CliRunner

    from fdi_cli.cli import main

    workdir.mkdir(parents=True, exist_ok=True)
    spec_path = workdir / "tank.yaml"
    spec_path.write_text(yaml.safe_dump(BASE_TANK, sort_keys=False), encoding="utf-8")
    signal.signal(signal.SIGALRM, _alarm)
    records = []
    for i, (label, kind, payload) in enumerate(cases):
        path = workdir / f"case{i:04d}.{'csv' if kind == 'monitor' else 'yaml'}"
        path.write_bytes(payload)
        out = workdir / f"out{i:04d}"
        args = {"validate": ["validate", str(path)], "check": ["check", str(path), "--json"],
                "design": ["design", str(path), "--out", str(out), "--runs", "5", "--json"],
                "monitor": ["monitor", str(spec_path), "--data", str(path), "--out", str(workdir / f"m{i}.csv"),
                            "--runs", "5"]}[kind]
        t0 = time.perf_counter()
        signal.alarm(TIME_CAP[kind])
        try:
            res = CliRunner().invoke(main, args)
            code, text, hung = res.exit_code, res.output, False
            if res.exception is not None and not isinstance(res.exception, SystemExit):
                text += f"\nTraceback: uncaught {type(res.exception).__name__}: {res.exception}"
        except _Timeout:
            code, text, hung = None, "", True
        finally:
            signal.alarm(0)
        records.append({"case": label, "command": kind, "exit_code": code, "seconds": round(time.perf_counter() - t0, 2),
                        "hung": hung, "traceback": "Traceback" in text, "internal": "internal error" in text,
                        "message": text.strip().splitlines()[-1][:300] if text.strip() else ""})
    return records


if __name__ == "__main__":
    import resource

    seed, count, workdir = int(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
    limit = int(sys.argv[4]) if len(sys.argv) > 4 else 4 * 1024 ** 3
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    for rec in run_cases(mutations(seed, count), workdir):
        print(json.dumps(rec), flush=True)
