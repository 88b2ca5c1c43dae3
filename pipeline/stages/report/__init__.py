"""Report stage: the study's tables, figures and headline, from the runs of a study directory.

Reads ``STUDY/v<speed>/{basic,alpha_pass,compensated,heldout}/<run>`` and
``STUDY/v<speed>/fit/coefficients.json``; writes into the job folder: ``tables/`` (the source's
table layout, CSV and Markdown), ``figures/`` (PNG), ``report.md`` (links the PNGs) and
``report.html`` (self-contained: PNGs embedded as data URIs, inline CSS). Every number comes from
the runs and the fitted coefficients; only the source's published tables are read as reference.

Modules: ``data`` (loading the study into frames), ``tables`` (tables and their Markdown),
``figures`` (matplotlib figures), ``sections`` (the report's Markdown sections) and ``document``
(the whole Markdown and its HTML page); this module runs the stage.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.files import atomic_path, write_csv, write_json

from .data import (ANALYSIS_2, GROUPS, HEADLINE_THETA_DEG, PAPER_TABLES, README, REPO, LoadedRun,
                   Study, Targets, algorithm_label, headline_theta_deg, load_study,
                   read_paper_tables, samples_frame, table_id)
from .document import CSS, build_markdown, markdown_to_html
from .figures import (ANALYSIS_LABEL, ANALYSIS_STYLE, THEORY_STYLE, fig06_radius_error,
                      fig07_error_vs_angle, fig08_ab, fig09_alpha, fig_per_radius, fig_speeds,
                      make_figures)
from .sections import (PACKAGES, alpha_section, assumptions_section, coefficients_section,
                       comparison_section, definitions_section, figures_section,
                       headline_section, metadata_section, tables_section, why_section)
from .tables import (LAYOUT_DIGITS, TABLE_LAYOUT, alpha_table, comparison_table, headline_table,
                     headline_wide, markdown_table, radius_error_table, reported_rows, why_table,
                     write_tables)

# The public names of the former single module, still importable from here.
__all__ = ["ANALYSIS_2", "ANALYSIS_LABEL", "ANALYSIS_STYLE", "CSS", "GROUPS", "HEADLINE_THETA_DEG",
           "LAYOUT_DIGITS", "PACKAGES", "PAPER_TABLES", "README", "REPO", "TABLE_LAYOUT",
           "THEORY_STYLE", "LoadedRun", "Study", "Targets", "algorithm_label", "alpha_section",
           "alpha_table", "assumptions_section", "build_markdown", "coefficients_section",
           "comparison_section", "comparison_table", "definitions_section", "fig06_radius_error",
           "fig07_error_vs_angle", "fig08_ab", "fig09_alpha", "fig_per_radius", "fig_speeds",
           "figures_section", "headline_section", "headline_table", "headline_theta_deg",
           "headline_wide", "load_study", "main", "make_figures", "markdown_table",
           "markdown_to_html", "metadata_section", "radius_error_table", "read_paper_tables",
           "samples_frame", "table_id", "tables_section", "why_section", "why_table",
           "write_tables"]


def _json_safe(value):
    """NaN (no value) as null, so report.json is strict JSON."""
    return None if isinstance(value, float) and not np.isfinite(value) else value


def _summary(study: Study, samples: pd.DataFrame, headline: pd.DataFrame, theta_deg: float,
             out_dir: Path) -> dict:
    """What the stage returns (and writes as report.json)."""
    rows = reported_rows(headline)
    return {"report": str(out_dir / "report.html"), "source": str(study.source),
            "headline_theta_deg": theta_deg,
            "headline": [{k: _json_safe(v) for k, v in row.items()}
                         for row in rows.drop(columns=["run"]).to_dict(orient="records")],
            "runs_read": len(study.runs), "runs_used": int(samples["run"].nunique()),
            "left_out": [r.folder for r in study.left_out] + study.unreadable,
            "all_pass": bool(rows.loc[rows["group"].isin(ANALYSIS_2), "verdict"]
                             .str.startswith("PASS").all())}


def _write_text(path: Path, text: str) -> None:
    """Write a text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def main(report_cfg, out_dir: Path) -> dict:
    """Run the stage: read the study at ``report.source``, write the report into ``out_dir``."""
    study = load_study(getattr(report_cfg, "source", None))  # refuses before writing anything
    samples = samples_frame(study)
    paper = read_paper_tables()
    theta_deg = headline_theta_deg(samples)
    headline = headline_table(samples, paper, theta_deg, study.targets)
    comparison = comparison_table(samples, paper) if paper is not None else None

    out_dir = Path(out_dir)
    tables_dir = out_dir / "tables"
    write_tables(samples, tables_dir)
    write_csv(tables_dir / "headline.csv", headline)
    if comparison is not None:
        write_csv(tables_dir / "comparison_source.csv", comparison)
    figures = make_figures(samples, study, theta_deg, out_dir / "figures")
    text = build_markdown(study, samples, headline, comparison, theta_deg, figures, out_dir)
    _write_text(out_dir / "report.md", text)
    _write_text(out_dir / "report.html", markdown_to_html(text, out_dir, "frtv-dart study report"))
    summary = _summary(study, samples, headline, theta_deg, out_dir)
    write_json(out_dir / "report.json", summary)
    print(f"report: {out_dir / 'report.html'}", flush=True)
    return summary
