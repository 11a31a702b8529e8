"""The report's reading aids: the summary box and the contents at the top, matrices as tables, check names
explained, noise listed, and result.json without the text "inf" (an infinite index is null plus a pointer)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from fdi_cli.cli import main

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_minimal_spec() -> dict:
    """The minimal spec of README "The spec"."""
    text = README.read_text(encoding="utf-8")
    start = text.index("```yaml", text.index("A minimal spec:")) + len("```yaml")
    return yaml.safe_load(text[start:text.index("```", start)])


@pytest.fixture(scope="module")
def tank_report(tmp_path_factory):
    """The README tank with a disturbance feedthrough (‖R_d‖₂ = ∞ in continuous time) and both noises declared."""
    tmp = tmp_path_factory.mktemp("tank")
    spec = readme_minimal_spec()
    spec["disturbances"][0]["D"] = [0.1]
    spec["noise"] = {"process": {"covariance": [[1e-6]]}, "measurement": {"covariance": [[1e-6]]}}
    spec["simulation"]["runs"] = 20
    path = tmp / "tank.yaml"
    path.write_text(yaml.safe_dump(spec))
    res = CliRunner().invoke(main, ["design", str(path), "--out", str(tmp / "r")])
    assert res.exit_code in (0, 1), res.output
    return tmp / "r", res.output


def test_report_opens_with_summary_box_and_contents(tank_report):
    folder, _ = tank_report
    md = (folder / "report.md").read_text().splitlines()
    assert md[0] == "# fdi report: tank" and md[2].startswith("> **Requirements: ")
    box = [line for line in md[2:] if line.startswith("> ")]
    assert any("Design `fdf`: order 1" in line and "J_th =" in line for line in box)
    assert any(line.startswith("> Assessment: 20 runs, FAR ") for line in box)
    sections = [line[3:] for line in md if line.startswith("## ")]
    contents = md[md.index("**Contents**") + 2: md.index("**Contents**") + 2 + len(sections)]
    def anchor(title):  # GitHub's rule, restated: lower case, punctuation dropped, spaces → -
        return re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")

    assert contents == [f"- [{s}](#{anchor(s)})" for s in sections]
    assert md.index("**Contents**") < md.index("## Model")
    html = (folder / "report.html").read_text()
    assert "<div class='summary'>" in html and "<h2 id='model'>Model</h2>" in html
    assert "<a href='#model'>Model</a>" in html and "<a href='#assessment-monte-carlo'>" in html


def test_noise_design_matrices_and_checks_are_readable(tank_report):
    md = (tank_report[0] / "report.md").read_text()
    assert "| noise | process (covariance 1e-06), measurement (covariance 1e-06) |" in md
    assert "| L (1 × 1) | 1 |" in md and "Design matrices: L = [" not in md
    row = next(r for r in md.splitlines() if r.startswith("| gain |"))
    assert len([c for c in row.strip("|").split("|") if c.strip()]) == 3  # name, value, what it is


def test_result_json_writes_no_inf_text(tank_report):
    folder, _ = tank_report
    text = (folder / "result.json").read_text()
    assert '"inf"' not in text and "Infinity" not in text and "NaN" not in text
    res = json.loads(text)
    assert res["design"]["indices"]["Rd_h2"] is None
    assert "/design/indices/Rd_h2" in res["infinite"]
    for pointer in res["infinite"]:  # every pointer names a null
        node = res
        for key in pointer.split("/")[1:]:
            node = node[int(key)] if isinstance(node, list) else node[key.replace("~1", "/").replace("~0", "~")]
        assert node is None, pointer
    assert "| ‖R_d‖₂ | ∞ |" in (folder / "report.md").read_text()


def significant_digits(number: str) -> int:
    """Digits of a decimal number's mantissa after its leading zeros ("0.0811017" → 6)."""
    return len(number.split("e")[0].replace(".", "").lstrip("0"))


def long_numbers(text: str) -> list[str]:
    """Decimal numbers of ``text`` printed with more than 6 significant digits."""
    return [x for x in re.findall(r"\d+\.\d+(?:e[-+]?\d+)?", text) if significant_digits(x) > 6]


def test_console_numbers_have_few_significant_digits(tank_report):
    assert long_numbers("achieved 42.62857142857143, 0.0811017") == ["42.62857142857143"]
    assert not long_numbers(tank_report[1])


def test_far_zero_is_not_drawn_as_a_floor(tmp_path):
    """FAR(J_th) = 0 beyond the largest fault-free maximum: the log-axis line stops there (no 1e-6 floor)."""
    import numpy as np

    from fdi_cli.report.plots import agg_pyplot
    from fdi_cli.report.threshold_plots import plot_far_curve

    plt = agg_pyplot()
    closed = []
    orig = plt.close
    plt.close = lambda fig: closed.append(fig)
    try:
        plot_far_curve(tmp_path / "far.png", np.linspace(0, 2, 11), np.array([1, .8, .5, .2, .1, 0, 0, 0, 0, 0, 0.]))
    finally:
        plt.close = orig
    ax = closed[0].axes[0]
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "FAR(J_th)"]
    assert np.all(line.get_ydata() > 0) and line.get_xdata().max() == pytest.approx(0.8)
    assert any("FAR = 0" in t.get_text() for t in ax.get_legend().get_texts())
    orig(closed[0])


def test_noise_covariances_are_written_compactly():
    from fdi_cli.report.markdown import _covariance

    assert _covariance(0.1 * np.eye(3)) == "0.1 I₃" and _covariance([[1e-6]]) == "1e-06"
    assert _covariance(np.diag([1.0, 2.0])) == "diag(1, 2)"
    assert _covariance([[2.0, 1.0], [1.0, 2.0]]) == "2 × 2, largest eigenvalue 3"


def test_guaranteed_sizes_are_named_as_guarantees(tank_report):
    """The threshold's guaranteed fault sizes are labelled as guarantees (console and report): next to a smaller
    fault that is detected, 'smallest detectable' read as a contradiction."""
    folder, output = tank_report
    md = (folder / "report.md").read_text()
    assert re.search(r"offset +detected .* guaranteed from: step \S+, constant \S+$", output, re.M), output
    assert "| guaranteed step size | guaranteed constant size |" in md
    assert "smaller faults may still be detected, without the guarantee" in md
    assert "smallest detectable" not in output + md.split("## Design")[0]
