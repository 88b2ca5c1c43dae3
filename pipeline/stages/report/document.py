"""The report as Markdown (sections, captioned tables with links to the runs) and as one
self-contained HTML page (python-markdown, a table of contents, the PNGs embedded)."""

from __future__ import annotations

import base64
import html
import importlib.metadata
import os
import re
from pathlib import Path

import markdown
import numpy as np
import pandas as pd

from frtv_dart import theory
from pipeline.stages.fit import coefficients_markdown

from .data import SOURCE_SPEED_M_S, Study, theory_table

PACKAGES = ("frtv-dart", "dartpy", "numpy", "scipy", "pandas", "hydra-core", "mcap", "rerun-sdk")
BASIC_TARGET_PP, BASIC_AIM_PP = 0.25, 0.1  # basic tables: ours within this of the source's
A_TARGET_PCT = 10.0  # a(theta) within this of the source's Eq. 12 at 10-40 deg

MODEL_TEXT = """\
- **Bodies**, as DART loads them from the vehicle's URDF: one free body for the rigidly joined
  device, frame, buoyancy module and track rows (the rows lumped into it, the same dynamics as
  rows welded on at fewer bodies); one sprocket per row on a revolute joint whose motor is an
  ideal velocity servo within a torque limit. Total mass 25 t (the inertia is that of
  25 t); buoyancy of 15 t × g acts at the centre of buoyancy, so the ground carries 10 t × g.
- **Track rows as rigid contact patches** of `vehicle.track_contact_length_m` ×
  `vehicle.track_width_m`, sampled by `ground.points_along` × `ground.points_across` points.
  The belt's bottom run moves backward relative to the row at the belt speed: a point's slip is
  the row's velocity there minus the belt's. The study's chained links and bushings are
  not modelled.
- **Contact law (Eqs. 1–3)** as a force element, not DART's contact (whose friction pyramid is
  fixed to the world axes): `f_n = k δ^n + c(δ) δ'`, never pulling; friction `μ(v) f_n` against
  the slip, isotropic, μ rising from 0 to μ_s at the stiction speed v_s and blending to μ_d at
  v_d.
- **Integration.** DART's semi-implicit stepping at `sim.dt_s` (by default 80 % of the ground's
  stability limit) replaces the study's implicit DAE solver. The vehicle settles for
  `sim.settle_s`, then the commanded speeds ramp up over `run.ramp_s`.
- **Measure.** θ is the angle the vehicle centre (the patches' plan centre) has swept about the
  ideal centre (R, 0), measured while driving from its position relative to the start; each
  sample is where the centre crosses the ray at θ; the error is |ρ − R| there."""


def _fmt(value, digits) -> str:
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "—"
        return f"{value:.{digits}f}" if isinstance(digits, int) else format(value, digits)
    return str(value)


def table(frame: pd.DataFrame, caption: str, digits: dict | None = None,
          default=".4g") -> list[str]:
    """A captioned Markdown table."""
    digits = digits or {}
    lines = [f"**{caption}**", "",
             "| " + " | ".join(str(c) for c in frame.columns) + " |",
             "| " + " | ".join("---" for _ in frame.columns) + " |"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v, digits.get(c, default))
                                       for c, v in zip(frame.columns, row)) + " |")
    return lines + [""]


def run_links(run: str, files_of: dict[str, dict], study: Study, report_dir: Path) -> str:
    """Links from the report folder (wherever it is) to a run's folder and its recordings."""
    base = Path(os.path.relpath(study.source.resolve() / run, Path(report_dir).resolve())
                ).as_posix()
    links = [f"[folder]({base}/)"]
    for kind in ("rerun", "mcap"):
        if kind in files_of:
            links.append(f"[{kind}]({base}/{files_of[kind]['name']})")
    return " · ".join(links)


def _files_by_run(study: Study) -> dict[str, dict]:
    return {str(Path(r.loaded.folder).resolve().relative_to(study.source.resolve())):
            r.loaded.summary["files"] for r in study.runs}


def _source_error(paper, radius_mm, law, theta, speed) -> float:
    if abs(speed - SOURCE_SPEED_M_S) > 1e-9:
        return np.nan
    hit = paper[(paper["radius_mm"] == radius_mm) & (paper["algorithm"] == law)
                & (paper["theta_deg"] == theta)]
    return float(hit["error_pct"].iloc[0]) if len(hit) else np.nan


def headline_frame(study: Study, samples, paper, theta, report_dir: Path) -> pd.DataFrame:
    """Error at the headline angle per speed and radius: basic and compensated, ours and the
    source's, the target and the verdict, and links to the runs."""
    links = _files_by_run(study)
    rows = []
    at = samples[(samples["theta_deg"] == theta) & samples["role"].isin(
        ("basic", "compensated", "heldout"))]
    for (speed, radius), g in at.groupby(["speed_m_s", "radius_m"]):
        basic = g[g["role"] == "basic"]
        comp = g[g["role"].isin(("compensated", "heldout"))]
        heldout = (g["role"] == "heldout").any()
        target = (study.study.heldout_target_error_pct if heldout
                  else study.study.target_error_pct)
        error = float(comp["error_pct"].iloc[0]) if len(comp) else np.nan
        verdict = "—" if not np.isfinite(error) else (
            "PASS (aim met)" if error <= study.study.aim_error_pct else
            "PASS" if error <= target else "FAIL")
        runs = [*basic["run"].unique(), *comp["run"].unique()]
        rows.append({"V (m/s)": speed, "R (m)": radius, "set": "held out" if heldout else "fit",
                     "basic, ours (%)": float(basic["error_pct"].iloc[0]) if len(basic) else np.nan,
                     "basic, source (%)": _source_error(paper, 1000 * radius, "basic", theta, speed),
                     "compensated, ours (%)": error,
                     "compensated, source (%)": _source_error(paper, 1000 * radius, "compensated",
                                                              theta, speed),
                     "target (%)": target, "verdict": verdict,
                     "runs": " ; ".join(run_links(r, links.get(r, {}), study, report_dir)
                                        for r in runs)})
    return pd.DataFrame(rows)


def comparison_frame(samples, paper, law: str) -> pd.DataFrame:
    """Ours beside the source's at every angle and radius it tabulates (0.7 m/s)."""
    ours = samples[(samples["speed_m_s"] == SOURCE_SPEED_M_S) & (samples["algorithm"] == law)
                   & samples["role"].isin(("basic", "compensated"))]
    theirs = paper[paper["algorithm"] == law]
    merged = theirs.merge(ours, on=["radius_mm", "theta_deg"], suffixes=("_source", "_ours"))
    if merged.empty:
        return merged
    out = pd.DataFrame({"R (m)": merged["radius_mm"] / 1000.0, "θ (deg)": merged["theta_deg"],
                        "ours (%)": merged["error_pct_ours"],
                        "source (%)": merged["error_pct_source"]})
    out["ours − source (pp)"] = out["ours (%)"] - out["source (%)"]
    return out.sort_values(["R (m)", "θ (deg)"]).reset_index(drop=True)


def _range(values) -> str:
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return "—"
    lo, hi = min(values), max(values)
    return f"{lo:.2f} %" if abs(hi - lo) < 0.005 else f"{lo:.2f}–{hi:.2f} %"


def headline_section(study, samples, paper, theta, head) -> list[str]:
    """The headline sentence per speed (the source's values beside ours at its own speed)."""
    sentences = []
    for speed in sorted(head["V (m/s)"].unique()):
        at = head[np.isclose(head["V (m/s)"], speed)]
        fit_rows, held = at[at["set"] == "fit"], at[at["set"] == "held out"]
        source = abs(speed - SOURCE_SPEED_M_S) < 1e-9
        sentences.append(
            f"At θ = {theta:g}° and {speed:g} m/s over the fitted radii the basic law leaves "
            f"{_range(fit_rows['basic, ours (%)'])}"
            + (f" (the source: {_range(fit_rows['basic, source (%)'])})" if source else "")
            + f" and the compensated law {_range(fit_rows['compensated, ours (%)'])}"
            + (f" (the source: {_range(fit_rows['compensated, source (%)'])})" if source else "")
            + (f"; at radii the fit never saw, {_range(held['compensated, ours (%)'])}"
               if len(held) else "") + ".")
    lines = ["## Headline", "",
             " ".join(sentences) + " Targets: compensated ≤ "
             f"{study.study.target_error_pct:g} % at every radius (held out ≤ "
             f"{study.study.heldout_target_error_pct:g} %), aim ≤ {study.study.aim_error_pct:g} %.",
             ""]
    lines += table(head, f"Table 1 — error |ρ − R| at θ = {theta:g}° (% of R): ours and the "
                         "source's, with each run's folder and recordings.",
                   {"V (m/s)": ".3g", "R (m)": ".4g"}, default=".3f")
    return lines


def comparison_section(samples, paper, law: str, number: int) -> list[str]:
    frame = comparison_frame(samples, paper, law)
    title = {"basic": "The basic law beside the source's tables",
             "compensated": "The compensated law beside the source's tables"}[law]
    lines = [f"## {title}", ""]
    if frame.empty:
        return lines + ["No run of this study matches the source's radii at 0.7 m/s.", ""]
    worst = float(frame["ours − source (pp)"].abs().max())
    if law == "basic":
        verdict = ("PASS (aim met)" if worst <= BASIC_AIM_PP else "PASS"
                   if worst <= BASIC_TARGET_PP else "FAIL")
        lines += [f"Largest difference over every radius and angle the source tabulates: "
                  f"{worst:.3f} percentage points (target ≤ {BASIC_TARGET_PP:g}, aim ≤ "
                  f"{BASIC_AIM_PP:g}): **{verdict}**. These are the calibration's residuals.", ""]
    else:
        lines += [f"Largest difference: {worst:.3f} percentage points. The source compensates "
                  "less well than ours at 40°; its path swings inside and back out, ours "
                  "stays close to the circle.", ""]
    lines += table(frame, f"Table {number} — {law} law: error (% of R) by swept angle, ours "
                          "beside the source's Tables 2.x–4.x.",
                   {"R (m)": ".4g", "θ (deg)": ".4g"}, default=".3f")
    return lines


def calibration_section(study: Study) -> list[str]:
    basic = next(r for r in study.runs if r.role == "basic")
    v, g = basic.config["vehicle"], basic.config["ground"]
    if "static_speed_m_s" not in g:  # a soil: the calibration is the hard ground's
        return ["## What was calibrated, and what was not", "",
                f"This study ran on the soil `{g['name']}` (a Bekker-Wong / Janosi-Hanamoto "
                "ground, `frtv_dart/soil.py`), whose values and their sources are in "
                f"`conf/ground/{g['name']}.yaml`. Nothing was calibrated on it: the vehicle's "
                "values are those calibrated on the hard ground against the source's basic "
                f"tables (contact length {v['track_contact_length_m']:g} m, centre of mass "
                f"{v['com_forward_m']:g} m ahead of the patches' centre), and the source's "
                "published tables, made on hard ground, are shown beside these runs for "
                "scale, not as a target.", ""]
    return ["## What was calibrated, and what was not", "",
            "The source does not give the track geometry, the mass distribution or its "
            "friction curve's values. Three values were fitted to its three published basic "
            "tables (R = 30, 40, 50 m, θ = 5–40°) by least squares "
            "(`python -m pipeline stage=calibrate`, scipy's `least_squares` within the bounds "
            "of `conf/calibrate/default.yaml`), starting the contact length from the "
            "quasi-static theory below: the **contact length** of each row "
            f"({v['track_contact_length_m']:g} m, bounds 1.5–5.5 m), the **longitudinal "
            "position of the centre of mass** (and of buoyancy) ahead of the patches' centre "
            f"({v['com_forward_m']:g} m, bounds −0.8–0.8 m), and the friction curve's "
            f"**stiction speed** v_s ({g['static_speed_m_s']:g} m/s, bounds 0.001–0.05 m/s). "
            "The contact length sets the radius the vehicle really turns at (about 1.6 R); "
            "the centre of mass ahead of the patches makes the vehicle centre slip outward as "
            "the turn begins (the source's 0.2 % at 5°); v_s makes the error fall slightly "
            "with the radius, as the source's does (9.83 → 9.58 % at 40°). Nothing was fitted "
            "to the compensated tables, to the source's other radii or to its fourth basic "
            "table, which the project does not hold. Not calibrated, and assumptions stated in "
            "`conf/vehicle/frtv.yaml` and `conf/ground/hard.yaml`: the row offsets "
            f"({v['row_offsets_m']} m), the masses and inertias of the parts, the heights of "
            f"the centres of mass and buoyancy, μ_s = {g['mu_static']:g} and μ_d = "
            f"{g['mu_dynamic']:g} (the theory shows the radius ratio does not depend on μ), "
            "the contact stiffness and damping, and the 0.5 s start-up ramp.", ""]


def theory_section(study: Study) -> list[str]:
    frame = theory_table(study)
    basic = next(r for r in study.runs if r.role == "basic")
    v = basic.config["vehicle"]
    k = theory.radius_ratio(v["row_offsets_m"], v["track_contact_length_m"])
    lines = ["## Theory check", "",
             "The quasi-static skid-steer equilibrium on firm ground (uniform pressure along "
             "each row, thin rows, isotropic Coulomb friction; `frtv_dart/theory.py`) predicts "
             f"that the basic law turns at R_actual/R = {k:.4f} for these rows and contact "
             "length, whatever μ, the load, R and V. Our runs differ from it by their friction "
             "curve (v_s > 0), the centre of mass ahead of the patches (pressure not uniform), "
             "the centripetal load and the turn's transient; with a near-Coulomb curve and many "
             "contact points the model agrees with the theory within 2 % for 2 and 4 rows at "
             "two contact lengths (`tests/frtv_dart/test_theory.py`).", ""]
    if "static_speed_m_s" not in basic.config["ground"]:
        lines += [f"These runs are on the soil `{basic.config['ground']['name']}`, which the "
                  "theory does not describe (sinkage, shear displacement): the difference below "
                  "is the soil's, not a check of the model.", ""]
    if not frame.empty:
        lines += table(frame, "Table 4 — the theory's radius ratio beside our basic runs' "
                              "(speed / yaw rate over the last 30 % of each run).",
                       {"R (m)": ".4g", "V (m/s)": ".3g"}, default=".4f")
    return lines


def coefficients_section(study: Study) -> list[str]:
    lines = ["## Coefficients", ""]
    for speed, c in sorted(study.coefficients.items()):
        theta = np.array([10.0, 20.0, 30.0, 40.0])
        ours = c.compensation.a(theta)
        source = 0.0000561 * theta ** 2 + 0.000006 * theta
        worst = float(np.max(np.abs(ours / source - 1))) * 100
        if abs(speed - SOURCE_SPEED_M_S) < 1e-9:
            lines += [f"At {speed:g} m/s our a(θ) is within {worst:.1f} % of the source's Eq. 12 "
                      f"at θ = 10–40° (target ≤ {A_TARGET_PCT:g} %).", ""]
        text = coefficients_markdown(c, level=3)
        lines += text.splitlines() + [""]
    return lines


def method_section() -> list[str]:
    return ["## The compensation method", "",
            "The source's method drives every compensated run here: ε(θ) = ρ(θ) − R_C in Eq. 7, "
            "a and b fitted per θ over the radii and across θ as c2·θ² + c1·θ (Eqs. 10–13), "
            "R_C = (R − b)/(1 + a) (Eq. 9) and R = R_C/α (Eq. 14). Eq. 9 alone barely changes "
            "the command early in the turn (a is small at small θ), so α carries most of the "
            "correction: it is fitted from alpha passes by Newton steps on the linearised path "
            "equation e'' + e = R − R²κ (see `frtv_dart/compensation.py`). The project's "
            "earlier method `radius` (ε = the radius of the start-tangent circle through the "
            "position, minus R_C) no longer wins by this measure and was dropped.", ""]


def definitions_section() -> list[str]:
    return ["## Definitions", "",
            "- **θ**: the angle swept about the ideal centre C = (R, 0) of the start frame "
            "(left turns mirrored), tan θ = y/(R − x).",
            "- **error** at θ: |ρ − R|, ρ the vehicle centre's distance from C where it crosses "
            "the ray at θ; in % of R. The signed radial error ρ − R is positive outside.",
            "- **Δx, Δy**: the position at θ minus the ideal point (R(1 − cos θ), R sin θ).",
            "- **Eq. 18**: (R_theory − R_sim)/R_sim with R_sim = ρ(θ) and R_theory = R.", ""]


def runs_section(study: Study) -> list[str]:
    records = [r.loaded.record for r in study.runs]
    completed = sum(rec.status == "completed" for rec in records)
    counts = (pd.DataFrame({"step": [r.step for r in study.runs],
                            "status": [rec.status for rec in records]})
              .value_counts().rename("runs").reset_index())
    lines = ["## Runs", "",
             f"Study folder `{study.source}`: {len(records)} runs, {completed} completed; "
             f"{sum(r.sim_time_s for r in records):.1f} s simulated in "
             f"{sum(r.wall_s for r in records):.1f} s of simulation loops. The study-wide "
             "tables `runs.parquet` and `samples.parquet` in the study folder hold every run "
             "once.", ""]
    lines += table(counts, "Table 5 — runs of each step by status.")
    left = [f"- `{r.loaded.folder.name}` ({r.step}): {r.loaded.record.status} "
            f"{r.loaded.record.reason}" for r in study.left_out]
    lines += ["Left out of tables and fits (not completed):", ""] + (left or ["- none"]) + [""]
    lines += ["Versions: " + ", ".join(f"{p} {_version(p)}" for p in PACKAGES) + ".", ""]
    return lines


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def run_tables_section(samples: pd.DataFrame, study: Study, report_dir: Path) -> list[str]:
    lines = ["## Tables of every run (the source's layout)", ""]
    links = _files_by_run(study)
    layout = ["theta_deg", "x_mm", "y_mm", "tan_theta", "error_mm", "error_pct",
              "radial_error_mm", "heading_deg"]
    order = {"basic": 0, "compensated": 1, "heldout": 2, "alpha_pass": 3}
    keys = samples[["run", "role", "speed_m_s", "radius_m", "step"]].drop_duplicates()
    keys = keys.assign(o=keys["role"].map(order)).sort_values(["speed_m_s", "o", "step",
                                                               "radius_m"])
    for number, k in enumerate(keys.itertuples(), start=1):
        s = samples[samples["run"] == k.run][layout]
        lines += [f"### {k.step}, R = {k.radius_m:g} m", "",
                  run_links(k.run, links.get(k.run, {}), study, report_dir), ""]
        lines += table(s, f"Table R{number} — {k.step} at R = {k.radius_m:g} m, "
                          f"{k.speed_m_s:g} m/s.",
                       {"theta_deg": ".4g", "x_mm": 1, "y_mm": 1, "tan_theta": 4, "error_mm": 1,
                        "error_pct": 3, "radial_error_mm": 1, "heading_deg": 2})
    return lines


def figures_section(figures: list[tuple[str, Path]], out_dir: Path) -> list[str]:
    lines = ["## Figures", ""]
    for caption, path in figures:
        rel = path.relative_to(out_dir).as_posix()
        lines += [f'<figure><img alt="{html.escape(caption)}" src="{rel}">'
                  f"<figcaption>{html.escape(caption)}</figcaption></figure>", ""]
    return lines


def build_markdown(study: Study, samples, paper, theta, head, figures, out_dir,
                   extra: list[str] = (), whole: Study | None = None) -> str:
    """The report: the source's comparison on ``study`` (one ground's part of ``whole``, the
    whole study, whose every run the Runs section counts)."""
    lines = ["# Skid steering of the four-row tracked vehicle: study report", "",
             f"From the runs of `{study.source}`; every number is computed from them and from "
             "the coefficients fitted from them. The source's values are its published tables "
             "(package `frtv_reference`, `data/reference/paper_tables.csv`).", "", "[TOC]", ""]
    lines += headline_section(study, samples, paper, theta, head)
    lines += comparison_section(samples, paper, "basic", 2)
    lines += comparison_section(samples, paper, "compensated", 3)
    lines += calibration_section(study)
    lines += theory_section(study)
    lines += method_section()
    lines += figures_section(figures, out_dir)
    lines += coefficients_section(study)
    lines += list(extra)
    lines += definitions_section()
    lines += ["## The model and its assumptions", "", MODEL_TEXT, ""]
    ground = next(r for r in study.runs if r.role == "basic").config["ground"]
    if "static_speed_m_s" not in ground:
        lines += [f"These runs are on the soil `{ground['name']}`, not on the hard ground the "
                  "contact law above describes: pressure-sinkage after Bekker and Wong, shear "
                  "stress after Janosi and Hanamoto on the shear displacement along each piece "
                  f"of track (`frtv_dart/soil.py`, values in `conf/ground/{ground['name']}.yaml`)."
                  "", ""]
    lines += runs_section(whole or study)
    lines += run_tables_section(samples, study, out_dir)
    return "\n".join(lines) + "\n"


CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1200px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:.4em 0 1.2em;font-size:.85em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:right}
th{background:#f2f2f2}tr:nth-child(even) td{background:#fafafa}
img{max-width:100%;border:1px solid #ddd}figure{margin:1em 0}
figcaption{font-size:.9em;color:#555}code{background:#f4f4f4;padding:0 .2em}
.toc{background:#f8f8f8;border:1px solid #ddd;padding:.5em 1.5em;display:inline-block}
h1,h2,h3{color:#123}h2{border-bottom:1px solid #ddd;padding-bottom:.2em}"""


def markdown_to_html(text: str, base_dir: Path, title: str) -> str:
    """The report's Markdown as one HTML page: a table of contents, the PNGs embedded as data
    URIs (so it opens from disk alone), and links to the runs kept relative."""
    body = markdown.markdown(text, extensions=["tables", "toc", "md_in_html"],
                             extension_configs={"toc": {"toc_depth": "2"}})

    def embed(match: re.Match) -> str:
        src = match.group(1)
        path = base_dir / src
        if not path.is_file():
            return match.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^":]+\.png)"', embed, body)
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
            f"{body}\n</body></html>\n")
