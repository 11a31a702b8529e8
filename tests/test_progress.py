"""Progress bars (fdi_cli.progress): drawn only when switched on, nested ones on one line, cleared when done."""

import io

import pytest

from fdi_cli import progress


@pytest.fixture
def stream():
    out = io.StringIO()
    progress.enable(out)
    yield out
    progress.disable()


def test_switched_off_draws_nothing(capsys):
    progress.disable()
    with progress.bar("work", total=3) as b:
        b.advance()
    progress.message("stage")
    assert list(progress.track([1, 2], "items")) == [1, 2]
    assert capsys.readouterr() == ("", "")


def test_bar_counts_and_clears_its_line(stream):
    with progress.bar("LMI refinement", total=4) as b:
        for _ in range(4):
            b.advance(note="γ = 1.5")
    text = stream.getvalue()
    assert "LMI refinement [" in text and "4/4" in text and "γ = 1.5" in text
    assert text.endswith("\r\x1b[K")  # a finished bar leaves no line behind


def test_nested_bars_share_one_line(stream, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # the line is cut to the terminal width
    for _ in progress.track(["a.yaml", "b.yaml"], "batch", str):
        for _ in progress.track([1, 2, 3], "Monte Carlo"):
            pass
    text = stream.getvalue()
    assert "batch [" in text and "2/2" in text and "a.yaml › Monte Carlo [" in text and "3/3" in text
    assert "\n" not in text  # redrawn in place


def test_a_forked_process_draws_nothing(tmp_path):
    """Batch workers (forked) share the terminal: only the process that switched bars on draws them."""
    import os

    with open(tmp_path / "err", "w") as out:
        progress.enable(out)
        try:
            pid = os.fork()
            if pid == 0:  # the child
                with progress.bar("child", total=1) as b:
                    b.advance()
                out.flush()
                os._exit(0)
            os.waitpid(pid, 0)
        finally:
            progress.disable()
    assert (tmp_path / "err").read_text() == ""


def test_a_message_goes_above_the_bar(stream):
    with progress.bar("work", total=2) as b:
        b.advance()
        progress.message("fdi: design ...")
    assert "\r\x1b[Kfdi: design ...\n" in stream.getvalue()


def test_a_failing_loop_closes_its_bar(stream):
    with pytest.raises(RuntimeError):
        for _ in progress.track([1, 2], "work"):
            raise RuntimeError
    with progress.bar("next", total=1) as b:  # drawn: the failed bar no longer counts as open
        b.advance()
    assert "next [" in stream.getvalue()
