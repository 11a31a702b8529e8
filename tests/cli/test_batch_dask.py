"""fdi batch on a Dask LocalCluster (fdi_cli/batch.py, fdi_cli/executor.py): a worker killed while it designs a spec
fails that spec only (exit 3 in its row); every other spec's result and report is intact."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

TANK = """fdi: 1
name: {name}
plant: {{domain: continuous, ts: 0.1, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}}
disturbances:
  - {{name: d, B: [0.1], D: [0.0], bound: {{l2: 1.0}}}}
faults:
  - {{name: sensor, kind: sensor, output: y1}}
design: {{method: fdf, options: {{poles: [-5.0]}}}}
evaluation: {{function: rms, window: 2.0, threshold: {{method: norm}}}}
simulation:
  duration: 20.0
  input: {{kind: step, value: [1.0]}}
  runs: {runs}
  scenarios:
    - {{name: offset, fault: sensor, shape: step, start: 10.0, magnitude: 0.5}}
"""


@pytest.mark.slow  # a LocalCluster and three designs of 20000 runs each (about 60 s on a busy machine)
def test_a_killed_worker_fails_only_the_spec_it_was_running(tmp_path):
    pytest.importorskip("dask.distributed")
    from fdi_cli.batch import run_batch, summary_table, write_junit
    from fdi_cli.executor import DaskExecutor

    files = []
    for name in ("a", "b", "c"):
        f = tmp_path / f"{name}.yaml"
        f.write_text(TANK.format(name=name, runs=20000))
        files.append(str(f))
    ex = DaskExecutor(workers=2)
    try:
        pids = ex.client.run(os.getpid)  # worker address -> process id
        result = {}
        thread = threading.Thread(target=lambda: result.update(rows=run_batch(files, out_root=tmp_path / "rep",
                                                                                executor=ex)))
        thread.start()
        victim = None
        deadline = time.time() + 60
        while victim is None and time.time() < deadline:
            busy = [addr for addr, keys in ex.client.processing().items() if keys]
            victim = busy[0] if busy else None
            time.sleep(0.05)
        assert victim is not None, "no spec started on the cluster"
        time.sleep(0.5)  # inside the design
        os.kill(pids[victim], signal.SIGKILL)
        thread.join(240)
        rows = result["rows"]
    finally:
        ex.close()
    failed = [r for r in rows if r["exit_code"] != 0]
    assert len(failed) == 1, summary_table(rows)
    assert failed[0]["exit_code"] == 3 and "Dask worker" in failed[0]["error"]
    for r in rows:
        if r is not failed[0]:
            assert r["error"] is None and r["far"] is not None
            assert (Path(tmp_path / "rep" / r["spec"]) / "result.json").is_file()
    write_junit(rows, tmp_path / "junit.xml")  # the JUnit report is written as for the local pool
    assert 'errors="1"' in (tmp_path / "junit.xml").read_text()
