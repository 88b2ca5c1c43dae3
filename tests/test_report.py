"""The report stage, on a tiny real study built by the CLI (basic, fit, alpha pass, compensated)."""

import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from pipeline.stages.report import markdown_to_html
from tests.conftest import ROOT, run_pipeline

# Three angles (5, 10, 15 deg): the radius method's fit has three terms and needs three angles.
MAX_HEADING_DEG = 15.0
FAST = [f"run.max_heading_deg={MAX_HEADING_DEG:g}", "log=off", "sim.output_rate_hz=10"]
FIGURES = ("fig06_radius_error", "fig07_error_vs_angle", "fig08_ab", "fig09_alpha",
           "fig11_turning_radius", "fig12_dx", "fig13_dy", "fig14_relative_radius_error")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A whole study at R = 30 and 40 m, reported by the study stage itself."""
    study_dir = tmp_path_factory.mktemp("study") / "study"
    proc = run_pipeline("stage=study", "study.radii_m=[30,40]", *FAST, f"hydra.run.dir={study_dir}")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert f"report: {study_dir / 'report' / 'report.html'}" in proc.stdout
    return study_dir


def run_samples(study_dir):
    """(group, folder) -> samples.csv of every run folder of the study."""
    out = {}
    for summary in study_dir.glob("v*/*/*/summary.json"):
        out[str(summary.parent.relative_to(study_dir))] = (
            json.loads(summary.read_text()), pd.read_csv(summary.parent / "samples.csv"))
    return out


def test_report_files_exist(study):
    report = study / "report"
    for name in ("report.md", "report.html", "report.json", "tables/all_runs.csv",
                 "tables/headline.csv", "tables/comparison_source.csv"):
        assert (report / name).is_file(), name
    for stem in FIGURES:
        png = report / "figures" / f"{stem}_v0.7.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
    # One CSV and one Markdown table per run, in the source's layout.
    paper_columns = list(pd.read_csv(ROOT / "data/reference/paper_tables.csv").columns)
    basic = pd.read_csv(report / "tables" / "basic_r30_v0.7.csv")
    assert list(basic.columns) == paper_columns
    assert (report / "tables" / "compensated-radius_r40_v0.7.md").is_file()
    assert not list(report.rglob(".*.partial"))


def test_markdown_links_every_figure_by_relative_path(study):
    text = (study / "report" / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert sorted(links) == sorted(f"figures/{stem}_v0.7.png" for stem in FIGURES)
    for section in ("## Headline", "## Ours beside the source's tables", "## Coefficients",
                    "## The model and its assumptions", "## Run metadata",
                    "## The α procedure (Eq. 14)"):
        assert section in text


def test_html_is_self_contained(study):
    page = (study / "report" / "report.html").read_text()
    assert page.count('src="data:image/png;base64,') == len(FIGURES)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    assert "<link" not in page and "<script" not in page
    assert "<table>" in page and "<style>" in page


def test_tables_hold_exactly_the_runs_samples(study):
    table = pd.read_csv(study / "report" / "tables" / "all_runs.csv")
    runs = run_samples(study)
    assert set(table["run"]) == set(runs)
    for folder, (summary, samples) in runs.items():
        ours = table[table["run"] == folder].sort_values("theta_deg")
        assert summary["status"] == "completed"
        np.testing.assert_allclose(ours["theta_deg"], samples["theta_deg"])
        np.testing.assert_allclose(ours["error_mm"], samples["error_mm"], rtol=1e-12)
        np.testing.assert_allclose(ours["error_pct"], samples["error_pct"], rtol=1e-12)
        np.testing.assert_allclose(ours["radius_mm"], 1000.0 * summary["config"]["run"]["radius_m"])


def test_headline_is_the_runs_error_at_the_last_angle(study):
    headline = pd.read_csv(study / "report" / "tables" / "headline.csv")
    summary = json.loads((study / "report" / "report.json").read_text())
    assert summary["headline_theta_deg"] == MAX_HEADING_DEG
    runs = run_samples(study)
    assert set(headline["run"]) == set(runs)
    for row in headline.itertuples():
        samples = runs[row.run][1]
        expected = samples.loc[samples["theta_deg"] == MAX_HEADING_DEG, "error_pct"].iloc[0]
        assert row.error_pct == pytest.approx(expected, rel=1e-12)
        if row.group == "compensated":
            ok = expected <= row.target_error_pct
            assert row.verdict.startswith("PASS") == ok
    # The source's own value at this angle, from its published table.
    paper = pd.read_csv(ROOT / "data/reference/paper_tables.csv")
    basic30 = headline[(headline["algorithm"] == "basic") & (headline["radius_m"] == 30)].iloc[0]
    theirs = paper[(paper["radius_mm"] == 30000) & (paper["algorithm"] == "basic")
                   & (paper["theta_deg"] == MAX_HEADING_DEG)]["error_pct"].iloc[0]
    assert basic30.source_error_pct == pytest.approx(theirs)


def test_runs_that_did_not_complete_are_listed_and_left_out(study, tmp_path):
    copy = tmp_path / "study"
    shutil.copytree(study, copy, ignore=shutil.ignore_patterns("report"))
    extra = copy / "v0.7" / "basic" / "basic_right_r50_v0.7_time_limited"
    proc = run_pipeline("stage=simulate", "run.radius_m=50", "run.time_limit_s=2", *FAST,
               f"hydra.run.dir={extra}")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((extra / "summary.json").read_text())["status"] == "time_limit"

    out = tmp_path / "report"
    proc = run_pipeline("stage=report", f"report.source={copy}", f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "report.json").read_text())
    assert summary["left_out"] == ["v0.7/basic/basic_right_r50_v0.7_time_limited"]
    table = pd.read_csv(out / "tables" / "all_runs.csv")
    assert 50.0 not in set(table["radius_m"])
    assert "basic_right_r50_v0.7_time_limited: time_limit" in (out / "report.md").read_text()


@pytest.mark.parametrize("source", ["/nonexistent", "EMPTY", None])
def test_report_without_runs_is_refused_and_writes_nothing(tmp_path, source):
    if source == "EMPTY":
        source = tmp_path / "empty"
        source.mkdir()
    out = tmp_path / "report"
    args = ["stage=report", f"hydra.run.dir={out}"]
    if source is not None:
        args.append(f"report.source={source}")
    proc = run_pipeline(*args, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: report.source "), proc.stderr
    assert not out.exists()


def test_markdown_to_html_renders_tables_lists_and_code(tmp_path):
    page = markdown_to_html("# T\n\n| a | b |\n| --- | --- |\n| 1 < 2 | `x` |\n\n- **one**\n"
                            "  continued\n- two\n\n```\nk: v\n```\n", tmp_path, "t")
    assert "<h1>T</h1>" in page
    assert "<td>1 &lt; 2</td><td><code>x</code></td>" in page
    assert "<li><strong>one</strong> continued</li><li>two</li>" in page
    assert "<pre><code>k: v</code></pre>" in page
