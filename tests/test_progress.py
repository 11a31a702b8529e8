"""Progress bars (fdi_cli.progress): drawn only when switched on, only the outermost one, cleared when done."""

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


def test_only_the_outermost_bar_is_drawn(stream):
    for _ in progress.track(["a.yaml", "b.yaml"], "batch", str):
        for _ in progress.track([1, 2, 3], "Monte Carlo"):
            pass
    text = stream.getvalue()
    assert "batch [" in text and "2/2" in text and "Monte Carlo" not in text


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
