"""The spec format reads the threshold registry whatever module is imported first (a threshold module imported
before the spec format once built the schema from a half-imported registry and rejected its own method)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODULES = ["fdi_cli.evaluation.statistical.chi2", "fdi_cli.evaluation.statistical.glr_thresholds",
           "fdi_cli.evaluation.norm.nominal", "fdi_cli.spec"]


@pytest.mark.parametrize("first", MODULES)
def test_every_threshold_method_is_in_the_schema_whatever_is_imported_first(first):
    code = (f"import {first}\n"
            "from fdi_cli.evaluation.registry import threshold_names\n"
            "from fdi_cli.spec.format import json_schema\n"
            "import json\n"
            "text = json.dumps(json_schema())\n"
            "missing = [n for n in threshold_names() if json.dumps(n) not in text]\n"
            "assert len(threshold_names()) >= 8 and not missing, missing\n")  # 8: the registry of this release
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
