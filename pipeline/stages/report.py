"""Report stage: the study's tables, figures and headline, from the runs of a study directory.

Reads ``STUDY/v<speed>/{basic,alpha_pass,compensated,heldout}/<run>`` and
``STUDY/v<speed>/fit/coefficients.json``; writes into the job folder: ``tables/`` (the source's
table layout, CSV and Markdown), ``figures/`` (PNG), ``report.md`` (links the PNGs) and
``report.html`` (self-contained: PNGs embedded as data URIs, inline CSS). Every number comes from
the runs and the fitted coefficients; only the source's published tables are read as reference.
"""

from __future__ import annotations

import base64
import html
import importlib.metadata
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from frtv_dart.compensation import (FORMS, Coefficients, relative_radius_error,
                                    simulated_radius_mm)
from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.params import ConfigError
from frtv_dart.record import STATUS_COMPLETED, RunRecord
from pipeline import runs
from pipeline.coefficients_io import COEFFICIENTS_FILE, read_coefficients
from pipeline.config import StudyConfig
from pipeline.files import atomic_path, write_csv, write_json
from pipeline.stages.fit import SOURCE_SPEED_M_S, coefficients_markdown

REPO = Path(__file__).resolve().parents[2]
PAPER_TABLES = REPO / "data" / "reference" / "paper_tables.csv"
README = REPO / "README.md"
# Sweep folders of one speed, in the order the study makes them.
GROUPS = ("basic", "alpha_pass", "compensated", "heldout")
TABLE_LAYOUT = ["table", "radius_mm", "algorithm"] + SAMPLE_COLUMNS
HEADLINE_THETA_DEG = 40.0  # the source's headline angle; a shorter study uses its last angle
PACKAGES = ("dartpy", "numpy", "pandas", "matplotlib", "hydra-core", "omegaconf")
ANALYSIS_2 = ("compensated", "heldout")  # groups driven with the full compensation


# --------------------------------------------------------------------------------------------
# Loading the study


@dataclass
class LoadedRun:
    """One run folder that could be read, and the sweep it belongs to."""

    group: str
    folder: str  # relative to the study directory
    record: RunRecord


@dataclass
class Targets:
    """The study's error targets at the headline angle (percent of R_target)."""

    target_error_pct: float
    aim_error_pct: float
    heldout_target_error_pct: float
    from_config: bool


@dataclass
class Study:
    """Everything the report reads from a study directory."""

    source: Path
    runs: list[LoadedRun]
    unreadable: list[str]
    coefficients: dict[float, Coefficients] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    config: dict | None = None
    overrides: list[str] = field(default_factory=list)
    targets: Targets | None = None


def _no_usable_runs(source, why: str) -> ConfigError:
    """The refusal when report.source holds nothing to report."""
    return ConfigError(f"report.source must be a study directory holding completed runs "
                       f"(STUDY/v<speed>/basic/<run>/summary.json, ...), got '{source}' ({why})")


def _group_dirs(source: Path) -> list[tuple[str, Path]]:
    """(group, folder) of every sweep folder of every speed folder of the study."""
    found = []
    for speed_dir in sorted(p for p in source.glob("v*") if p.is_dir()):
        for group in GROUPS:
            if (speed_dir / group).is_dir():
                found.append((group, speed_dir / group))
    return found


def _load_group(source: Path, group: str, sweep_dir: Path) -> tuple[list[LoadedRun], list[str]]:
    """The readable runs of one sweep folder, and a line for each folder that is not."""
    loaded, unreadable = [], []
    for folder in runs.run_folders(sweep_dir):
        rel = str(folder.relative_to(source))
        try:
            loaded.append(LoadedRun(group, rel, runs.load_run(folder, with_trajectory=False)))
        except runs.RunFolderError as exc:
            unreadable.append(f"{rel}: {exc}")
    return loaded, unreadable


def _read_yaml(path: Path):
    """A YAML file as plain data (None when absent or unreadable)."""
    from omegaconf import OmegaConf
    try:
        node = OmegaConf.load(path)
    except Exception:  # a report must not fail on a damaged Hydra file
        return None
    try:
        return OmegaConf.to_container(node, resolve=True)
    except Exception:
        return OmegaConf.to_container(node, resolve=False)


def _targets(config: dict | None) -> Targets:
    """Targets from the study's own config, else the defaults of its schema."""
    defaults = StudyConfig()
    study = (config or {}).get("study") or {}
    keys = ("target_error_pct", "aim_error_pct", "heldout_target_error_pct")
    values = {k: float(study.get(k, getattr(defaults, k))) for k in keys}
    return Targets(**values, from_config=all(k in study for k in keys))


def _load_coefficients(study: Study, speeds) -> None:
    """coefficients.json of every speed; a missing one is noted, not fatal."""
    for speed in speeds:
        path = study.source / f"v{speed:g}" / "fit" / COEFFICIENTS_FILE
        try:
            study.coefficients[speed] = read_coefficients(path, key="report.source")[0]
        except ConfigError as exc:
            study.notes.append(f"no coefficients for {speed:g} m/s: {exc}")


def load_study(source) -> Study:
    """Read a study directory (raises ConfigError naming report.source when it holds no runs)."""
    if not source:
        raise ConfigError("report.source must be a study directory (the folder stage=study "
                          "wrote), got None")
    source = Path(source)
    if not source.is_dir():
        raise _no_usable_runs(source, "no such directory")
    loaded, unreadable = [], []
    for group, sweep_dir in _group_dirs(source):
        got, bad = _load_group(source, group, sweep_dir)
        loaded += got
        unreadable += bad
    if not any(r.record.status == STATUS_COMPLETED for r in loaded):
        raise _no_usable_runs(source, f"{len(loaded)} runs read, none completed")
    config = _read_yaml(source / ".hydra" / "config.yaml")
    study = Study(source=source, runs=loaded, unreadable=unreadable,
                  config=config if isinstance(config, dict) else None,
                  overrides=_read_yaml(source / ".hydra" / "overrides.yaml") or [])
    study.targets = _targets(study.config)
    _load_coefficients(study, sorted({_speed(r.record) for r in loaded}))
    return study


# --------------------------------------------------------------------------------------------
# The samples of every usable run, with the derived quantities the figures need


def _speed(record: RunRecord) -> float:
    """The run's forward speed (m/s)."""
    return float(record.config["run"]["speed_m_s"])


def algorithm_label(steering: dict) -> str:
    """``basic``, ``compensated-<method>``, or ``compensated-<method>-ab`` (a, b alone)."""
    if steering.get("law") != "compensated":
        return "basic"
    return f"compensated-{steering.get('method')}" + ("" if steering.get("use_alpha") else "-ab")


def table_id(group: str, algorithm: str, radius_m: float, speed_m_s: float) -> str:
    """Name of one table (and its files): ``compensated-radius_r30_v0.7``; held-out runs are
    prefixed ``heldout_`` (the algorithm alone tells the other sweeps apart)."""
    prefix = "heldout_" if group == "heldout" else ""
    return f"{prefix}{algorithm}_r{radius_m:g}_v{speed_m_s:g}"


def _run_samples(run: LoadedRun) -> pd.DataFrame:
    """One run's samples in the source's layout plus radius, position and Eq. 18 columns."""
    config, steering = run.record.config, run.record.config["steering"]
    radius_m, speed = float(config["run"]["radius_m"]), _speed(run.record)
    s = run.record.samples[SAMPLE_COLUMNS].copy()
    algorithm = algorithm_label(steering)
    s.insert(0, "table", table_id(run.group, algorithm, radius_m, speed))
    s.insert(1, "radius_mm", 1000.0 * radius_m)
    s.insert(2, "algorithm", algorithm)
    s["speed_m_s"], s["group"], s["run"] = speed, run.group, run.folder
    s["radius_m"], s["method"] = radius_m, steering.get("method") or ""
    # Left turns mirror x; every derived quantity is in the right-turn frame.
    x_right_mm = s["x_mm"].abs() if config["run"].get("direction") == "left" else s["x_mm"]
    theta = np.radians(s["theta_deg"])
    s["r_sim_mm"] = simulated_radius_mm(x_right_mm, s["y_mm"], s["theta_deg"])
    s["radius_error_mm"] = s["r_sim_mm"] - s["radius_mm"]
    s["rel_radius_error_pct"] = 100.0 * relative_radius_error(s["radius_mm"], s["r_sim_mm"])
    s["dx_mm"] = x_right_mm - s["radius_mm"] * (1.0 - np.cos(theta))
    s["dy_mm"] = s["y_mm"] - s["radius_mm"] * np.sin(theta)
    return s


def samples_frame(study: Study) -> pd.DataFrame:
    """Samples of every completed run (failed and incomplete runs are left out)."""
    frames = [_run_samples(r) for r in study.runs if r.record.status == STATUS_COMPLETED]
    return pd.concat(frames, ignore_index=True)


def headline_theta_deg(samples: pd.DataFrame) -> float:
    """40 deg when every run reached it, else the largest angle every run reached."""
    common = None
    for _, s in samples.groupby("run"):
        angles = set(s["theta_deg"][s["theta_deg"] > 0])
        common = angles if common is None else common & angles
    if not common:
        return float(samples["theta_deg"].max())
    return HEADLINE_THETA_DEG if HEADLINE_THETA_DEG in common else float(max(common))


# --------------------------------------------------------------------------------------------
# Tables


def read_paper_tables() -> pd.DataFrame | None:
    """The source's published Tables 2.1-4.2 (None if the reference file is missing)."""
    return pd.read_csv(PAPER_TABLES) if PAPER_TABLES.is_file() else None


def _fmt(value, digits: int | str) -> str:
    """One table cell: a float with the given decimals or format, NaN as a dash."""
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "—"
        return f"{value:.{digits}f}" if isinstance(digits, int) else format(value, digits)
    return str(value)


def markdown_table(frame: pd.DataFrame, digits: dict | None = None, default=".4g") -> str:
    """A DataFrame as a Markdown table; ``digits`` maps column -> decimals (or a format)."""
    digits = digits or {}
    lines = ["| " + " | ".join(str(c) for c in frame.columns) + " |",
             "| " + " | ".join("---" for _ in frame.columns) + " |"]
    for row in frame.itertuples(index=False):
        cells = [_fmt(v, digits.get(c, default)) for c, v in zip(frame.columns, row)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


LAYOUT_DIGITS = {"radius_mm": 0, "theta_deg": ".4g", "x_mm": 1, "y_mm": 1, "tan_theta": 4,
                 "error_mm": 1, "error_pct": 3}


def write_tables(samples: pd.DataFrame, tables_dir: Path) -> list[str]:
    """One CSV and one Markdown table per run in the source's layout, and all_runs.csv."""
    tables_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for name, table in samples.groupby("table", sort=False):
        layout = table[TABLE_LAYOUT]
        write_csv(tables_dir / f"{name}.csv", layout)
        with atomic_path(tables_dir / f"{name}.md") as tmp:
            tmp.write_text(f"# {name}\n\n{markdown_table(layout, LAYOUT_DIGITS)}\n")
        names.append(name)
    write_csv(tables_dir / "all_runs.csv", samples)
    return names


def _error_at(samples: pd.DataFrame, theta_deg: float) -> pd.DataFrame:
    """The sample rows at one rotated angle."""
    return samples[samples["theta_deg"] == theta_deg]


def _verdict(error_pct: float, target_pct: float, aim_pct: float) -> str:
    """PASS / FAIL against the target, and whether the aim is met too."""
    if not np.isfinite(error_pct):
        return "—"
    if error_pct <= aim_pct:
        return "PASS (aim met)"
    return "PASS" if error_pct <= target_pct else "FAIL"


def headline_table(samples: pd.DataFrame, paper: pd.DataFrame | None, theta_deg: float,
                   targets: Targets) -> pd.DataFrame:
    """Error at the headline angle of every usable run, the source's beside it, and verdicts."""
    at = _error_at(samples, theta_deg)
    rows = []
    for r in at.itertuples():
        compensated = r.group in ANALYSIS_2
        target = (targets.heldout_target_error_pct if r.group == "heldout"
                  else targets.target_error_pct) if compensated else np.nan
        rows.append({"speed_m_s": r.speed_m_s, "group": r.group, "algorithm": r.algorithm,
                     "radius_m": r.radius_m, "theta_deg": theta_deg, "error_mm": r.error_mm,
                     "error_pct": r.error_pct,
                     "source_error_pct": _paper_value(paper, r.radius_mm, r.algorithm,
                                                      theta_deg, r.speed_m_s),
                     "target_error_pct": target,
                     "verdict": _verdict(r.error_pct, target, targets.aim_error_pct)
                     if compensated else "—",
                     "run": r.run})
    return pd.DataFrame(rows)


def _paper_value(paper, radius_mm: float, algorithm: str, theta_deg: float, speed: float) -> float:
    """The source's error_pct for this radius, law and angle (its own runs were at 0.7 m/s)."""
    if paper is None or abs(speed - SOURCE_SPEED_M_S) > 1e-9 or algorithm.endswith("-ab"):
        return np.nan
    law = "basic" if algorithm == "basic" else "compensated"
    hit = paper[(paper["radius_mm"] == radius_mm) & (paper["algorithm"] == law)
                & (paper["theta_deg"] == theta_deg)]
    return float(hit["error_pct"].iloc[0]) if len(hit) else np.nan


def headline_wide(headline: pd.DataFrame, speed: float) -> pd.DataFrame:
    """One row per radius: basic, each compensation method with its verdict, the source's."""
    h = headline[(headline["speed_m_s"] == speed) & (headline["group"] != "alpha_pass")]
    rows = []
    for radius, g in h.groupby("radius_m"):
        row = {"R (m)": radius, "set": "held out" if (g["group"] == "heldout").any()
               else "fit radii"}
        basic = g[g["algorithm"] == "basic"]
        row["basic, ours (%)"] = basic["error_pct"].iloc[0] if len(basic) else np.nan
        row["basic, source (%)"] = _first(g, "algorithm", "basic", "source_error_pct")
        for algorithm in _compensated(g["algorithm"]):
            one = g[g["algorithm"] == algorithm].iloc[0]
            row[f"{algorithm}, ours (%)"] = one["error_pct"]
            row[f"{algorithm} verdict"] = one["verdict"]
        row["compensated, source (%)"] = g.loc[g["algorithm"] != "basic", "source_error_pct"].max()
        rows.append(row)
    return pd.DataFrame(rows)


def _compensated(algorithms: pd.Series) -> list[str]:
    """The compensated algorithms present, the source's method first, then the rest."""
    present = set(algorithms) - {"basic"}
    return sorted(present, key=lambda a: (0 if "source" in a else 1, a))


def _first(frame: pd.DataFrame, key: str, value, column: str) -> float:
    """``column`` of the first row whose ``key`` equals ``value`` (NaN if none)."""
    hit = frame[frame[key] == value]
    return float(hit[column].iloc[0]) if len(hit) else np.nan


def comparison_table(samples: pd.DataFrame, paper: pd.DataFrame) -> pd.DataFrame:
    """error_pct at each angle, ours beside the source's, for the radii the source gives."""
    ours = samples[(samples["speed_m_s"] == SOURCE_SPEED_M_S)
                   & samples["group"].isin(("basic", "compensated"))]
    rows = []
    for (radius_mm, theta), g in ours.groupby(["radius_mm", "theta_deg"]):
        theirs = paper[(paper["radius_mm"] == radius_mm) & (paper["theta_deg"] == theta)]
        if theirs.empty:
            continue
        row = {"R (m)": radius_mm / 1000.0, "θ (deg)": theta}
        row["basic, ours (%)"] = _first(g, "algorithm", "basic", "error_pct")
        row["basic, source (%)"] = _first(theirs, "algorithm", "basic", "error_pct")
        for algorithm in _compensated(g["algorithm"]):
            row[f"{algorithm}, ours (%)"] = _first(g, "algorithm", algorithm, "error_pct")
        row["compensated, source (%)"] = _first(theirs, "algorithm", "compensated", "error_pct")
        rows.append(row)
    return pd.DataFrame(rows)


def why_table(samples: pd.DataFrame, coefficients: Coefficients, speed: float) -> pd.DataFrame:
    """At the smallest basic radius: position error vs radius error by angle, and the radius
    each method commands (Eq. 9 alone and with Eq. 14), as a reduction of R_target."""
    basic = samples[(samples["group"] == "basic") & (samples["speed_m_s"] == speed)
                    & (samples["theta_deg"] > 0)]
    radius_m = basic["radius_m"].min()
    basic = basic[basic["radius_m"] == radius_m]
    rows = []
    for r in basic.itertuples():
        row = {"θ (deg)": r.theta_deg, "ε source = position error (mm)": r.error_mm,
               "ε radius = R_sim − R (mm)": r.radius_error_mm,
               "R_sim − R (% of R)": 100.0 * r.radius_error_mm / r.radius_mm}
        for method, fit in coefficients.methods.items():
            row[f"{method}: R − R_C, Eq. 9 (mm)"] = 1000.0 * (
                radius_m - fit.commanded_radius_m(radius_m, r.theta_deg, use_alpha=False))
            if fit.alpha is not None:
                row[f"{method}: R − R_C/α, Eqs. 9+14 (mm)"] = 1000.0 * (
                    radius_m - fit.commanded_radius_m(radius_m, r.theta_deg, use_alpha=True))
        rows.append(row)
    return pd.DataFrame(rows)


def alpha_table(coefficients: Coefficients) -> pd.DataFrame:
    """α data (mean over radii of R_sim/R_target in the a, b-only runs) beside its fit."""
    rows = []
    for method, fit in coefficients.methods.items():
        data = coefficients.sources.get("alpha", {}).get(method, {}).get("alpha_data", [])
        for d in data:
            rows.append({"method": method, "θ (deg)": d["theta_deg"], "α data": d["alpha"],
                         "α std over radii": d.get("alpha_std", np.nan),
                         "radii": d.get("n_radii", np.nan),
                         "α fit": float(fit.alpha(d["theta_deg"])) if fit.alpha else np.nan})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# Figures (matplotlib's object API with the Agg canvas: no global backend, no display)

THEORY_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.2}
ANALYSIS_STYLE = {"basic": {"color": "tab:red", "marker": "o"},
                  "compensated-source": {"color": "tab:orange", "marker": "s"},
                  "compensated-radius": {"color": "tab:blue", "marker": "^"}}
ANALYSIS_LABEL = {"basic": "Analysis 1 (basic)",
                  "compensated-source": "Analysis 2 (compensated, method source)",
                  "compensated-radius": "Analysis 2 (compensated, method radius)"}


def _figure(n_panels: int, panel_size=(5.0, 3.8), ncols: int | None = None):
    """A Figure with a grid of axes (returned flat, spare panels hidden)."""
    from matplotlib.figure import Figure
    ncols = ncols or (1 if n_panels == 1 else 2 if n_panels <= 4 else 3)
    nrows = int(np.ceil(n_panels / ncols))
    fig = Figure(figsize=(panel_size[0] * ncols, panel_size[1] * nrows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _save(fig, path: Path) -> Path:
    """Write a figure as PNG atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path


def _theta_colours(thetas):
    """One colour per angle along viridis, so neighbouring angles look alike."""
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    return {t: cmap(i / max(1, len(thetas) - 1)) for i, t in enumerate(thetas)}


def fig06_radius_error(samples: pd.DataFrame, coefficients: Coefficients | None, path: Path):
    """Fig. 6: ε vs target radius, one line per θ, both ε definitions (basic runs)."""
    basic = samples[(samples["group"] == "basic") & (samples["theta_deg"] > 0)]
    thetas = sorted(basic["theta_deg"].unique())
    colours = _theta_colours(thetas)
    fig, axes = _figure(2)
    panels = (("source", "error_mm", "ε = position error (mm)"),
              ("radius", "radius_error_mm", "ε = R_sim − R (mm)"))
    for ax, (method, column, ylabel) in zip(axes, panels):
        for theta in thetas:
            g = basic[basic["theta_deg"] == theta].sort_values("radius_m")
            ax.plot(g["radius_m"], g[column], "o", color=colours[theta], label=f"θ = {theta:g}°")
            _draw_eq7_line(ax, coefficients, method, theta, g["radius_m"], colours[theta])
        ax.set(xlabel="target radius R (m)", ylabel=ylabel,
               title=f"method {method}: data (dots), ε = a·R + b per θ (lines)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    return _save(fig, path)


def _draw_eq7_line(ax, coefficients, method, theta, radii_m, colour) -> None:
    """The per-angle straight line ε = a R + b of Eq. 7, from the fitted per-θ a and b."""
    if coefficients is None or method not in coefficients.methods:
        return
    per = coefficients.methods[method].per_theta
    hit = per[per["theta_deg"] == theta] if len(per) else per
    if len(hit) == 0:
        return
    r_mm = 1000.0 * np.array([radii_m.min(), radii_m.max()])
    ax.plot(r_mm / 1000.0, hit["a"].iloc[0] * r_mm + hit["b"].iloc[0], "-", color=colour, lw=1)


def fig07_error_vs_angle(samples: pd.DataFrame, path: Path):
    """Fig. 7: the study's error (%) vs rotated angle, one line per radius, per algorithm."""
    data = samples[samples["group"].isin(("basic",) + ANALYSIS_2)]
    algorithms = [a for a in ANALYSIS_STYLE if a in set(data["algorithm"])]
    fig, axes = _figure(len(algorithms), ncols=len(algorithms))
    for ax, algorithm in zip(axes, algorithms):
        for radius, g in data[data["algorithm"] == algorithm].groupby("radius_m"):
            ax.plot(g["theta_deg"], g["error_pct"], marker="o", ms=3, label=f"R = {radius:g} m")
        ax.set(xlabel="rotated angle θ (deg)", ylabel="error (% of R)", title=algorithm)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def _fine_theta(per_theta: pd.DataFrame) -> np.ndarray:
    """A dense θ grid (deg) from 0 to the largest fitted angle, for smooth curves."""
    return np.linspace(0.0, float(per_theta["theta_deg"].max()), 100)


def fig08_ab(coefficients: Coefficients, path: Path):
    """Fig. 8: a(θ) and b(θ), per-angle data vs the fitted quadratics, for each method."""
    methods = list(coefficients.methods)
    fig, axes = _figure(2 * len(methods))
    for i, method in enumerate(methods):
        fit = coefficients.methods[method]
        theta = _fine_theta(fit.per_theta)
        for ax, name, curve, unit in ((axes[2 * i], "a", fit.a, "(mm/mm)"),
                                      (axes[2 * i + 1], "b", fit.b, "(mm)")):
            ax.plot(fit.per_theta["theta_deg"], fit.per_theta[name], "o", label="data (Eq. 7)")
            ax.plot(theta, curve(theta), "-", label=f"fit: {_formula(curve)}")
            ax.set(xlabel="rotated angle θ (deg)", ylabel=f"{name} {unit}",
                   title=f"method {method}: {name}(θ), R² = {curve.r2:.4f}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    return _save(fig, path)


def _formula(curve) -> str:
    """A fitted curve as text, e.g. ``+0.00355·θ -1.46e-06·θ²``."""
    terms = FORMS[curve.form]
    return " ".join(f"{c:+.3g}" + ("" if t == "1" else "·" + t.replace("theta", "θ")
                                   .replace("^2", "²"))
                    for c, t in zip(curve.coefficients, terms))


def fig09_alpha(coefficients: Coefficients, alpha: pd.DataFrame, path: Path):
    """Fig. 9: α(θ) data (mean ± std over radii) vs the fitted quadratic, for each method."""
    methods = [m for m in coefficients.methods if coefficients.methods[m].alpha is not None]
    fig, axes = _figure(max(1, len(methods)))
    for ax, method in zip(axes, methods):
        curve = coefficients.methods[method].alpha
        data = alpha[alpha["method"] == method]
        ax.errorbar(data["θ (deg)"], data["α data"], yerr=data["α std over radii"], fmt="o",
                    capsize=3, label="data: mean of R_sim/R_target over radii (± std)")
        theta = np.linspace(0.0, float(data["θ (deg)"].max()), 100)
        ax.plot(theta, curve(theta), "-", label=f"fit: {_formula(curve)}")
        ax.set(xlabel="rotated angle θ (deg)", ylabel="α (1)",
               title=f"method {method}: α(θ), R² = {curve.r2:.4f}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def fig_per_radius(samples: pd.DataFrame, column: str, ylabel: str, theory, title: str,
                   path: Path, scale: float = 1.0):
    """Figs. 11-14: one panel per radius, Theory vs Analysis 1 (basic) vs Analysis 2
    (``scale`` converts the column to the plotted unit)."""
    data = samples[samples["group"].isin(("basic",) + ANALYSIS_2) & (samples["theta_deg"] > 0)]
    radii = sorted(data["radius_m"].unique())
    fig, axes = _figure(len(radii))
    for ax, radius in zip(axes, radii):
        at = data[data["radius_m"] == radius]
        if theory is not None:
            theta = np.linspace(0.0, float(at["theta_deg"].max()), 50)
            ax.plot(theta, np.full_like(theta, theory(radius)), label="Theory", **THEORY_STYLE)
        for algorithm, style in ANALYSIS_STYLE.items():
            g = at[at["algorithm"] == algorithm].sort_values("theta_deg")
            if len(g):
                ax.plot(g["theta_deg"], scale * g[column], ms=4, label=ANALYSIS_LABEL[algorithm],
                        **style)
        held = " (held out)" if (at["group"] == "heldout").any() else ""
        ax.set(xlabel="rotated angle θ (deg)", ylabel=ylabel, title=f"R = {radius:g} m{held}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def fig_speeds(coefficients: dict[float, Coefficients], theta_deg: float, path: Path):
    """a(θ), b(θ) and α(θ) at the headline angle vs driving speed, per method."""
    fig, axes = _figure(3, ncols=3)
    speeds = sorted(coefficients)
    methods = sorted({m for c in coefficients.values() for m in c.methods})
    for ax, name, unit in zip(axes, ("a", "b", "alpha"), ("(mm/mm)", "(mm)", "(1)")):
        for method in methods:
            values = [_curve_value(coefficients[v], method, name, theta_deg) for v in speeds]
            ax.plot(speeds, values, marker="o", label=f"method {method}")
        ax.set(xlabel="forward speed V_n (m/s)", ylabel=f"{name.replace('alpha', 'α')} {unit}",
               title=f"{name.replace('alpha', 'α')}({theta_deg:g}°) vs speed")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def _curve_value(coefficients: Coefficients, method: str, name: str, theta_deg: float) -> float:
    """a, b or alpha of one method at one angle (NaN if not fitted)."""
    fit = coefficients.methods.get(method)
    curve = getattr(fit, name, None) if fit is not None else None
    return float(curve(theta_deg)) if curve is not None else np.nan


def make_figures(samples: pd.DataFrame, study: Study, theta_deg: float,
                 figures_dir: Path) -> list[tuple[str, Path]]:
    """Every figure, per speed; returns (caption, path) in report order."""
    figures_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for speed, s in samples.groupby("speed_m_s"):
        out += _speed_figures(s, study.coefficients.get(speed), speed, figures_dir)
    if len(study.coefficients) > 1:
        path = fig_speeds(study.coefficients, theta_deg, figures_dir / "fig_speeds.png")
        out.append((f"a, b and α at θ = {theta_deg:g}° vs forward speed, per method.", path))
    return out


def _speed_figures(s: pd.DataFrame, coefficients, speed: float, figures_dir: Path):
    """The figures of one speed's runs."""
    v, out = f"v{speed:g}", []
    tag = f"({speed:g} m/s)"
    if (s["group"] == "basic").any():
        out.append((f"Fig. 6 {tag}: radius error ε vs target radius at each θ, basic runs; left "
                    "the source's ε (position error), right ε = R_sim − R_target.",
                    fig06_radius_error(s, coefficients,
                                       figures_dir / f"fig06_radius_error_{v}.png")))
    out.append((f"Fig. 7 {tag}: the study's error (% of R) vs rotated angle, one line per radius.",
                fig07_error_vs_angle(s, figures_dir / f"fig07_error_vs_angle_{v}.png")))
    if coefficients is not None:
        out.append((f"Fig. 8 {tag}: a(θ) and b(θ), per-angle data (slope and intercept of Eq. 7 "
                    "over the radii) and the fitted curves, both methods.",
                    fig08_ab(coefficients, figures_dir / f"fig08_ab_{v}.png")))
        alpha = alpha_table(coefficients)
        if len(alpha):
            out.append((f"Fig. 9 {tag}: α(θ) data and fit, both methods.",
                        fig09_alpha(coefficients, alpha, figures_dir / f"fig09_alpha_{v}.png")))
    per_radius = (
        ("fig11_turning_radius", "r_sim_mm", "turning radius R_sim (m)", lambda r: r, 1e-3,
         "Fig. 11: turning radius vs rotated angle"),
        ("fig12_dx", "dx_mm", "Δx = x_sim − R(1 − cos θ) (mm)", lambda r: 0.0, 1.0,
         "Fig. 12: Δx vs rotated angle"),
        ("fig13_dy", "dy_mm", "Δy = y_sim − R sin θ (mm)", lambda r: 0.0, 1.0,
         "Fig. 13: Δy vs rotated angle"),
        ("fig14_relative_radius_error", "rel_radius_error_pct",
         "(R_theory − R_sim) / R_sim (%)", lambda r: 0.0, 1.0,
         "Fig. 14: relative turning-radius error (Eq. 18)"),
    )
    for stem, column, ylabel, theory, scale, title in per_radius:
        path = fig_per_radius(s, column, ylabel, theory, f"{title} {tag}",
                              figures_dir / f"{stem}_{v}.png", scale)
        out.append((f"{title} {tag}: Theory vs Analysis 1 (basic) vs Analysis 2 (compensated, "
                    "each method), one panel per radius.", path))
    return out


# --------------------------------------------------------------------------------------------
# The report text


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
        h = headline[(headline["speed_m_s"] == speed) & (headline["group"] != "alpha_pass")]
        fit_set = h[h["group"] != "heldout"]
        parts = [f"basic {_range(fit_set.loc[fit_set['algorithm'] == 'basic', 'error_pct'])}"]
        for algorithm in _compensated(fit_set["algorithm"]):
            parts.append(f"{algorithm} "
                         f"{_range(fit_set.loc[fit_set['algorithm'] == algorithm, 'error_pct'])}")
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


def radius_error_table(samples: pd.DataFrame, speed: float) -> pd.DataFrame:
    """R_sim − R_target by angle and algorithm at the smallest radius with a basic run."""
    s = samples[(samples["speed_m_s"] == speed) & (samples["theta_deg"] > 0)]
    radius_m = s.loc[s["group"] == "basic", "radius_m"].min()
    s = s[(s["radius_m"] == radius_m) & (s["group"] != "heldout")]
    table = s.pivot_table(index="theta_deg", columns="algorithm", values="radius_error_mm")
    return table.reset_index().rename(columns={"theta_deg": "θ (deg)"})


def _why_numbers(samples: pd.DataFrame, coefficients: Coefficients, why: pd.DataFrame,
                 speed: float) -> list[str]:
    """The argument in this study's own numbers, at the first sampled angle."""
    methods = coefficients.methods
    if not {"source", "radius"} <= set(methods) or why.empty:
        return []
    first = why.iloc[0]
    theta = float(first["θ (deg)"])
    basic = samples[(samples["group"] == "basic") & (samples["speed_m_s"] == speed)]
    radius_m = basic["radius_m"].min()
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
                for r in study.runs if r.record.status != STATUS_COMPLETED]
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
        lines += [f"### {name}", "", markdown_table(table[TABLE_LAYOUT], LAYOUT_DIGITS), ""]
    return lines


def figures_section(figures: list[tuple[str, Path]], out_dir: Path) -> list[str]:
    """Each figure as a Markdown image with its caption, linked by relative path."""
    lines = ["## Figures", ""]
    for caption, path in figures:
        lines += [f"![{caption}]({path.relative_to(out_dir).as_posix()})", "", f"*{caption}*", ""]
    return lines


# --------------------------------------------------------------------------------------------
# Markdown -> self-contained HTML (only the subset this report writes)

CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1200px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:.8em 0;font-size:.85em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:right}
th{background:#f2f2f2}tr:nth-child(even) td{background:#fafafa}
img{max-width:100%;border:1px solid #ddd}figure{margin:1em 0}
figcaption{font-size:.9em;color:#555}code{background:#f4f4f4;padding:0 .2em}
pre{background:#f4f4f4;padding:.8em;overflow:auto;font-size:.8em}
h1,h2,h3,h4{color:#123}h2{border-bottom:1px solid #ddd;padding-bottom:.2em}"""


def _inline(text: str) -> str:
    """Escape, then `code`, **bold** and *italic*."""
    text = html.escape(text, quote=False)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", text)
    return re.sub(r"(?<![\w*])\*(?!\s)([^*]+?)\*(?![\w*])", r"<em>\1</em>", text)


def _table_html(rows: list[str]) -> str:
    """Markdown table rows (header, separator, body) as an HTML table."""
    cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
    head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
    body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>"
                   for row in cells[2:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _image_html(line: str, base_dir: Path) -> str:
    """A Markdown image line as a figure with the PNG embedded as a data URI."""
    alt, src = re.fullmatch(r"!\[(.*)\]\((.*)\)", line.strip()).groups()
    data = base64.b64encode((base_dir / src).read_bytes()).decode("ascii")
    return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
            "</figure>")


def markdown_to_html(text: str, base_dir: Path, title: str) -> str:
    """Convert this report's Markdown (headings, paragraphs, lists, tables, images, code
    blocks) to one HTML page with inline CSS and embedded images."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("```")),
                     len(lines))
            out.append("<pre><code>" + html.escape("\n".join(lines[i + 1:j])) + "</code></pre>")
            i = j + 1
        elif m := re.match(r"^(#{1,6}) (.*)", line):
            out.append(f"<h{len(m.group(1))}>{_inline(m.group(2))}</h{len(m.group(1))}>")
            i += 1
        elif line.startswith("|"):
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out.append(_table_html(lines[i:j]))
            i = j
        elif line.startswith("!["):
            out.append(_image_html(line, base_dir))
            i += 1
        elif line.startswith("- "):
            items = []
            while i < len(lines) and (lines[i].startswith("- ") or
                                      (lines[i].startswith("  ") and items)):
                if lines[i].startswith("- "):
                    items.append(lines[i][2:])
                else:
                    items[-1] += " " + lines[i].strip()
                i += 1
            out.append("<ul>" + "".join(f"<li>{_inline(t)}</li>" for t in items) + "</ul>")
        elif not line.strip():
            i += 1
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not re.match(r"^(#|\||!\[|- |```)",
                                                                        lines[i]):
                para.append(lines[i].strip())
                i += 1
            out.append(f"<p>{_inline(' '.join(para))}</p>")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
            + "\n".join(out) + "\n</body></html>\n")


# --------------------------------------------------------------------------------------------
# The stage


def build_markdown(study: Study, samples: pd.DataFrame, headline: pd.DataFrame,
                   comparison, theta_deg: float, figures, out_dir: Path) -> str:
    """The whole report as Markdown."""
    speed = SOURCE_SPEED_M_S if SOURCE_SPEED_M_S in study.coefficients else (
        min(study.coefficients) if study.coefficients else None)
    lines = ["# Skid steering of the four-row tracked vehicle: study report", "",
             f"From the runs in `{study.source}`. Every number below is computed from those runs "
             "and the coefficients fitted from them; the source's values come from its published "
             "tables (`data/reference/paper_tables.csv`).", ""]
    lines += headline_section(headline, theta_deg, study.targets)
    lines += comparison_section(comparison)
    lines += why_section(samples, study.coefficients.get(speed), headline, speed)
    lines += alpha_section(study)
    lines += definitions_section()
    lines += figures_section(figures, out_dir)
    lines += coefficients_section(study)
    lines += assumptions_section()
    lines += metadata_section(study, samples)
    lines += tables_section(samples)
    return "\n".join(lines) + "\n"


def _json_safe(value):
    """NaN (no value) as null, so report.json is strict JSON."""
    return None if isinstance(value, float) and not np.isfinite(value) else value


def _summary(study: Study, samples: pd.DataFrame, headline: pd.DataFrame, theta_deg: float,
             out_dir: Path) -> dict:
    """What the stage returns (and writes as report.json)."""
    rows = headline[headline["group"] != "alpha_pass"]
    return {"report": str(out_dir / "report.html"), "source": str(study.source),
            "headline_theta_deg": theta_deg,
            "headline": [{k: _json_safe(v) for k, v in row.items()}
                         for row in rows.drop(columns=["run"]).to_dict(orient="records")],
            "runs_read": len(study.runs), "runs_used": int(samples["run"].nunique()),
            "left_out": [r.folder for r in study.runs if r.record.status != STATUS_COMPLETED]
            + study.unreadable,
            "all_pass": bool(rows.loc[rows["group"].isin(ANALYSIS_2), "verdict"]
                             .str.startswith("PASS").all())}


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
    with atomic_path(out_dir / "report.md") as tmp:
        tmp.write_text(text)
    page = markdown_to_html(text, out_dir, "frtv-dart study report")
    with atomic_path(out_dir / "report.html") as tmp:
        tmp.write_text(page)
    summary = _summary(study, samples, headline, theta_deg, out_dir)
    write_json(out_dir / "report.json", summary)
    print(f"report: {out_dir / 'report.html'}", flush=True)
    return summary
