"""The report's Markdown sections, each a list of lines, from the study and its tables."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import numpy as np
import pandas as pd

from frtv_dart.compensation import Coefficients
from pipeline.stages.fit import coefficients_markdown

from .data import README, Study, Targets
from .tables import (alpha_table, compensated_algorithms, headline_wide, layout_markdown,
                     markdown_table, radius_error_table, reported_rows, smallest_basic_radius,
                     why_table)

PACKAGES = ("dartpy", "numpy", "pandas", "matplotlib", "hydra-core", "omegaconf")


def _range(values) -> str:
    """'lo–hi %' of the finite values (one value when they agree)."""
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return "—"
    lo, hi = min(values), max(values)
    return f"{lo:.2f} %" if abs(hi - lo) < 0.005 else f"{lo:.2f}–{hi:.2f} %"


def headline_section(headline: pd.DataFrame, theta_deg: float, targets: Targets) -> list[str]:
    """Headline sentences and the per-radius table of each speed."""
    lines = ["## Headline", ""]
    for speed in sorted(headline["speed_m_s"].unique()):
        h = reported_rows(headline, speed)
        fit_set = h[h["group"] != "heldout"]
        parts = [f"{a} {_range(fit_set.loc[fit_set['algorithm'] == a, 'error_pct'])}"
                 for a in ["basic", *compensated_algorithms(fit_set["algorithm"])]]
        theirs = ""
        if h["source_error_pct"].notna().any():
            radii = ", ".join(f"{r:g}" for r in sorted(
                h.loc[h["source_error_pct"].notna(), "radius_m"].unique()))
            theirs = (f" The source: basic "
                      f"{_range(h.loc[h['algorithm'] == 'basic', 'source_error_pct'])} → "
                      f"compensated {_range(h.loc[h['algorithm'] != 'basic', 'source_error_pct'])}"
                      f" at its radii ({radii} m).")
        lines += [f"**{speed:g} m/s, error at θ = {theta_deg:g}° over the fitted radii:** "
                  + "; ".join(parts) + "." + theirs, "",
                  markdown_table(headline_wide(headline, speed), {"R (m)": ".4g"},
                                 default=".3f"), ""]
    lines += [f"Targets at θ = {theta_deg:g}°: compensated error ≤ {targets.target_error_pct:g} % "
              f"(PASS), aim ≤ {targets.aim_error_pct:g} % (PASS, aim met); held-out radii "
              f"≤ {targets.heldout_target_error_pct:g} %. "
              + ("Taken from the study's config (`study.*`)." if targets.from_config
                 else "The study's config was not found: these are the schema's defaults."), ""]
    return lines


def comparison_section(comparison: pd.DataFrame | None) -> list[str]:
    """Ours beside the source's published tables."""
    lines = ["## Ours beside the source's tables", ""]
    if comparison is None or comparison.empty:
        return lines + ["No run of this study matches a radius, speed (0.7 m/s) and angle of the "
                        "source's tables.", ""]
    return lines + ["The study's error (% of R_target) at each rotated angle, at the radii the "
                    "source tabulates (its Tables 2.1–4.2; our speed 0.7 m/s as in the source).",
                    "", markdown_table(comparison, {"R (m)": ".4g", "θ (deg)": ".4g"},
                                       default=".3f"), ""]


def why_section(samples: pd.DataFrame, coefficients: Coefficients | None, headline: pd.DataFrame,
                speed) -> list[str]:
    """Why the source's procedure (ε = position error) compensates less than ε = radius error."""
    lines = ["## Why the source's procedure leaves more error on our model", "",
             "Method `source` follows the source: ε in Eq. 7 is the study's *position* error at θ, "
             "the distance from the ideal circle point. That is not a radius error: a path of the "
             "wrong radius R + ΔR leaves the ideal point by only ΔR·2 sin(θ/2), so at small θ "
             "the position error is tiny though the radius error is already large, and Eq. 9 "
             "(R_C = (R − b)/(1 + a)) barely shortens the commanded radius early in the turn. "
             "What is left is handed to α (Eq. 14), which divides the command as if the driven "
             "radius were proportional to the commanded one; but it responds with a slope 1 + a "
             "and an offset b (Eq. 7 with ε = R_sim − R_C), so a large α correction overshoots. "
             "Method `radius` (added beside it) uses ε = R_sim(θ) − R_C, the error of the "
             "turning radius itself, in the same Eqs. 7–9, with a constant term added to the θ "
             "fits of a and b because the radius error does not vanish as θ → 0; α is then left "
             "with a small residual.", ""]
    if coefficients is None or not (samples["group"] == "basic").any():
        return lines + _method_verdict(headline)
    why = why_table(samples, coefficients, speed)
    lines += _why_numbers(samples, coefficients, why, speed)
    lines += [f"Basic run at the smallest radius ({speed:g} m/s): its two ε, and how much each "
              "method shortens the commanded radius at the same angle:", "",
              markdown_table(why, {"θ (deg)": ".4g"}, default=".1f"), "",
              "Turning-radius error R_sim − R (mm) each algorithm then drives at that radius:", "",
              markdown_table(radius_error_table(samples, speed), {"θ (deg)": ".4g"},
                             default=".0f"), ""]
    return lines + _method_verdict(headline)


def _why_numbers(samples: pd.DataFrame, coefficients: Coefficients, why: pd.DataFrame,
                 speed: float) -> list[str]:
    """The argument in this study's own numbers, at the first sampled angle."""
    methods = coefficients.methods
    if not {"source", "radius"} <= set(methods) or why.empty:
        return []
    first = why.iloc[0]
    theta = float(first["θ (deg)"])
    radius_m = smallest_basic_radius(samples, speed)
    text = (f"In numbers: at R = {radius_m:g} m and θ = {theta:g}° the basic run's position error "
            f"is {first['ε source = position error (mm)']:.0f} mm while its turning radius is "
            f"already {first['ε radius = R_sim − R (mm)']:.0f} mm "
            f"({first['R_sim − R (% of R)']:.1f} %) too large; Eq. 9 with method source's a, b "
            f"shortens the command by {first['source: R − R_C, Eq. 9 (mm)']:.0f} mm, method "
            f"radius's by {first['radius: R − R_C, Eq. 9 (mm)']:.0f} mm.")
    if methods["source"].alpha is not None and methods["radius"].alpha is not None:
        slope = 1.0 + float(methods["radius"].a(theta))
        text += (f" α then has to carry the rest: α(θ = {theta:g}°) = "
                 f"{float(methods['source'].alpha(theta)):.3f} for method source against "
                 f"{float(methods['radius'].alpha(theta)):.3f} for method radius, while the "
                 f"driven radius responds to the commanded one with slope 1 + a ≈ {slope:.3f}.")
    comp = samples[(samples["group"] == "compensated") & (samples["radius_m"] == radius_m)
                   & (samples["speed_m_s"] == speed) & (samples["theta_deg"] > 0)]
    for algorithm in ("compensated-source", "compensated-radius"):
        err = comp.loc[comp["algorithm"] == algorithm, "radius_error_mm"]
        if len(err):
            text += (f" With {algorithm} the vehicle drives R_sim − R between {err.min():.0f} and "
                     f"{err.max():.0f} mm.")
    return [text, ""]


def _method_verdict(headline: pd.DataFrame) -> list[str]:
    """Which method left less error at the headline angle, from the runs."""
    comp = headline[headline["group"] == "compensated"]
    means = comp.groupby("algorithm")["error_pct"].mean()
    if not {"compensated-source", "compensated-radius"} <= set(means.index):
        return []
    better = means.idxmin()
    return [f"At θ = {comp['theta_deg'].iloc[0]:g}° the mean error over the fitted radii is "
            f"{means['compensated-source']:.3f} % with method `source` and "
            f"{means['compensated-radius']:.3f} % with method `radius`: on these runs "
            f"`{better.removeprefix('compensated-')}` is the better compensation.", ""]


def alpha_section(study: Study) -> list[str]:
    """How α (Eq. 14) was obtained, with its data."""
    lines = ["## The α procedure (Eq. 14)", "",
             "The source gives α only as a figure. Here: (1) the vehicle drives every radius with "
             "the a, b compensation alone (Eq. 9, `steering.use_alpha=false`, the `alpha_pass` "
             "runs); (2) at each θ, α(θ) = mean over the radii of R_sim(θ)/R_target, the ratio "
             "of the radius it still drives to the one wanted; (3) α(θ) is fitted as "
             "c2·θ² + c1·θ + c0; (4) the compensated runs command R = R_C/α(θ) in Eqs. 16–17, "
             "scheduled by the rotated angle measured while driving.", ""]
    for speed, c in sorted(study.coefficients.items()):
        table = alpha_table(c)
        if len(table):
            lines += [f"α data and fit at {speed:g} m/s:", "",
                      markdown_table(table, {"θ (deg)": ".4g", "radii": ".0f"}, default=".5f"), ""]
    return lines


def definitions_section() -> list[str]:
    """The quantities the figures and tables use."""
    return ["## Definitions", "",
            "- **Error** (the source's, its tables): |(x, y) − (R(1 − cos θ), R sin θ)| at the "
            "heading θ actually reached, in mm and in % of R_target.",
            "- **Simulated turning radius R_sim(θ)**: the radius of the circle that leaves the "
            "start tangent to the initial heading and comes closest to the position (x, y) reached "
            "at heading θ: R_sim = (x(1 − cos θ) + y sin θ) / (2(1 − cos θ)) (least squares; |x| "
            "for left turns).",
            "- **Δx, Δy**: the simulated position minus the ideal point at the same θ: "
            "Δx = x − R(1 − cos θ), Δy = y − R sin θ (R = R_target; 'Theory' is Δx = Δy = 0).",
            "- **Relative turning-radius error** (Eq. 18): (R_theory − R_sim)/R_sim with "
            "R_theory = R_target, in %.",
            "- **Analysis 1**: basic law (Eqs. 16–17). **Analysis 2**: compensated law "
            "(Eqs. 9, 14 then 16–17), one line per compensation method.", ""]


def coefficients_section(study: Study) -> list[str]:
    """The fitted coefficients of every speed, as stage=fit renders them."""
    lines = ["## Coefficients", ""]
    for speed, c in sorted(study.coefficients.items()):
        text = coefficients_markdown(c)
        # Nest the fit stage's headings under this section.
        lines += [re.sub(r"^(#+)", r"##\1", line) for line in text.splitlines()] + [""]
    lines += [f"- {note}" for note in study.notes]
    return lines + [""]


def assumptions_section() -> list[str]:
    """The model's assumptions, as README.md states them."""
    text = README.read_text() if README.is_file() else ""
    match = re.search(r"^## The model and its assumptions\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    body = match.group(1).strip() if match else (
        "- DART rigid multibody vehicle, 25 t inertia, 10 t underwater weight (buoyancy force).\n"
        "- Each track row is a rigid contact patch; the study's contact law Eqs. 1–3 as a force "
        "element.\n- Geometry the source does not give is assumed in `conf/vehicle/frtv.yaml`.")
    return ["## The model and its assumptions", "", body, ""]


def metadata_section(study: Study, samples: pd.DataFrame) -> list[str]:
    """Runs, their statuses, what was left out, times, versions and the study config."""
    records = [r.record for r in study.runs]
    counts = (pd.DataFrame({"group": [r.group for r in study.runs],
                            "status": [r.status for r in records]})
              .value_counts().rename("runs").reset_index())
    left_out = [f"{r.folder}: {r.record.status} {r.record.reason}".strip()
                for r in study.left_out]
    left_out += [f"unreadable {u}" for u in study.unreadable]
    lines = ["## Run metadata", "",
             f"Study directory `{study.source}`: {len(records)} runs read, "
             f"{samples['run'].nunique()} completed and used; "
             f"{sum(r.sim_time_s for r in records):.1f} s simulated in "
             f"{sum(r.wall_s for r in records):.1f} s wall (simulation loops).", "",
             markdown_table(counts), "",
             "Left out of tables and fits (failed, time limit or incomplete):", ""]
    lines += [f"- `{item}`" for item in left_out] or ["- none"]
    lines += ["", "Versions: " + ", ".join(f"{p} {_version(p)}" for p in PACKAGES) + ".", ""]
    lines += _config_block(study)
    return lines


def _version(package: str) -> str:
    """Installed version of a distribution, or 'not installed'."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _config_block(study: Study) -> list[str]:
    """The study's config (study, run, sim, vehicle, ground) as a YAML code block."""
    from omegaconf import OmegaConf
    if study.config is None:
        return ["The study's config (`.hydra/config.yaml`) was not found.", ""]
    keep = {k: study.config[k] for k in ("study", "run", "sim", "vehicle", "ground")
            if k in study.config}
    return ["Study config (from `.hydra/config.yaml`; command-line overrides: "
            f"`{' '.join(study.overrides) or 'none'}`):", "", "```",
            OmegaConf.to_yaml(OmegaConf.create(keep)).rstrip(), "```", ""]


def tables_section(samples: pd.DataFrame) -> list[str]:
    """Every usable run's table in the source's layout."""
    lines = ["## Tables (the source's layout)", "",
             "One table per run (also `tables/<name>.csv` and `.md`; all of them in "
             "`tables/all_runs.csv` with the derived columns r_sim_mm, radius_error_mm, "
             "rel_radius_error_pct, dx_mm, dy_mm).", ""]
    order = {g: i for i, g in enumerate(("basic", "compensated", "heldout", "alpha_pass"))}
    ordered = samples.sort_values(["speed_m_s", "group", "algorithm", "radius_m"],
                                  key=lambda c: c.map(order) if c.name == "group" else c,
                                  kind="stable")
    for name, table in ordered.groupby("table", sort=False):
        lines += [f"### {name}", "", layout_markdown(table), ""]
    return lines


def figures_section(figures: list[tuple[str, Path]], out_dir: Path) -> list[str]:
    """Each figure as a Markdown image with its caption, linked by relative path."""
    lines = ["## Figures", ""]
    for caption, path in figures:
        lines += [f"![{caption}]({path.relative_to(out_dir).as_posix()})", "", f"*{caption}*", ""]
    return lines
