"""Fuzzing the command line with mutated specs and CSVs (tests/fuzz.py): every case ends with an exit code
of its class (0/1 for a valid spec, 2 for bad input, 3 only for a method that does not apply or numerics
that failed, never "internal error"), no traceback, no hang past the caps (validate/check 15 s,
design/monitor 45 s), within a 4 GiB address space.

CI runs FDI_FUZZ_CASES cases (default 120 × FDI_SLOW_BUDGET); `make test-all` runs 1500."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from budget import SLOW as BUDGET

HERE = Path(__file__).resolve().parents[1]

CASES = int(os.environ.get("FDI_FUZZ_CASES", max(40, int(120 * BUDGET))))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_mutated_inputs_end_cleanly(seed, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(HERE.parent)}
    proc = subprocess.run([sys.executable, str(HERE / "fuzz.py"), str(seed), str(CASES // 2), str(tmp_path)],
                          capture_output=True, text=True, timeout=60 + 10 * CASES, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(records) >= CASES // 2
    bad = [r for r in records if r["hung"] or r["traceback"] or r["internal"] or r["exit_code"] not in (0, 1, 2, 3)]
    assert not bad, "\n".join(f"{r['case']} [{r['command']}] exit {r['exit_code']} {r['seconds']} s: {r['message']}"
                              for r in bad[:20])
    codes = {r["exit_code"] for r in records}
    assert 2 in codes and codes & {0, 1}  # the corpus exercises both refusals and valid specs


def test_the_generator_is_seeded_and_varied():
    sys.path.insert(0, str(HERE))
    from fuzz import mutations

    a, b = mutations(5, 60), mutations(5, 60)
    assert [(x[0], x[1], x[2]) for x in a] == [(x[0], x[1], x[2]) for x in b]
    kinds = {x[1] for x in a}
    assert {"validate", "check", "design", "monitor"} <= kinds
    assert len({x[0] for x in a}) > 40
