"""Tables: Markdown rendering, the per-run tables in the source's layout, the headline with its
verdicts, ours beside the source's, and the tables behind the 'why' and α sections."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from frtv_dart.compensation import Coefficients
from frtv_dart.metrics import SAMPLE_COLUMNS
from pipeline.files import atomic_path, write_csv
from pipeline.stages.fit import SOURCE_SPEED_M_S

from .data import ANALYSIS_2, Targets

TABLE_LAYOUT = ["table", "radius_mm", "algorithm"] + SAMPLE_COLUMNS
LAYOUT_DIGITS = {"radius_mm": 0, "theta_deg": ".4g", "x_mm": 1, "y_mm": 1, "tan_theta": 4,
                 "error_mm": 1, "error_pct": 3}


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


def layout_markdown(table: pd.DataFrame) -> str:
    """One run's samples as a Markdown table in the source's layout."""
    return markdown_table(table[TABLE_LAYOUT], LAYOUT_DIGITS)


def write_tables(samples: pd.DataFrame, tables_dir: Path) -> list[str]:
    """One CSV and one Markdown table per run in the source's layout, and all_runs.csv."""
    tables_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for name, table in samples.groupby("table", sort=False):
        write_csv(tables_dir / f"{name}.csv", table[TABLE_LAYOUT])
        with atomic_path(tables_dir / f"{name}.md") as tmp:
            tmp.write_text(f"# {name}\n\n{layout_markdown(table)}\n")
        names.append(name)
    write_csv(tables_dir / "all_runs.csv", samples)
    return names


def _first(frame: pd.DataFrame, key: str, value, column: str) -> float:
    """``column`` of the first row whose ``key`` equals ``value`` (NaN if none)."""
    hit = frame[frame[key] == value]
    return float(hit[column].iloc[0]) if len(hit) else np.nan


def compensated_algorithms(algorithms: pd.Series) -> list[str]:
    """The compensated algorithms present, the source's method first, then the rest."""
    present = set(algorithms) - {"basic"}
    return sorted(present, key=lambda a: (0 if "source" in a else 1, a))


def smallest_basic_radius(samples: pd.DataFrame, speed: float) -> float:
    """The smallest radius (m) driven by a basic run at this speed (past θ = 0)."""
    basic = samples[(samples["group"] == "basic") & (samples["speed_m_s"] == speed)
                    & (samples["theta_deg"] > 0)]
    return basic["radius_m"].min()


# --------------------------------------------------------------------------------------------
# The headline and the comparison with the source


def _verdict(error_pct: float, target_pct: float, aim_pct: float) -> str:
    """PASS / FAIL against the target, and whether the aim is met too."""
    if not np.isfinite(error_pct):
        return "—"
    if error_pct <= aim_pct:
        return "PASS (aim met)"
    return "PASS" if error_pct <= target_pct else "FAIL"


def _paper_value(paper, radius_mm: float, algorithm: str, theta_deg: float, speed: float) -> float:
    """The source's error_pct for this radius, law and angle (its own runs were at 0.7 m/s)."""
    if paper is None or abs(speed - SOURCE_SPEED_M_S) > 1e-9 or algorithm.endswith("-ab"):
        return np.nan
    law = "basic" if algorithm == "basic" else "compensated"
    hit = paper[(paper["radius_mm"] == radius_mm) & (paper["algorithm"] == law)
                & (paper["theta_deg"] == theta_deg)]
    return float(hit["error_pct"].iloc[0]) if len(hit) else np.nan


def headline_table(samples: pd.DataFrame, paper: pd.DataFrame | None, theta_deg: float,
                   targets: Targets) -> pd.DataFrame:
    """Error at the headline angle of every usable run, the source's beside it, and verdicts."""
    rows = []
    for r in samples[samples["theta_deg"] == theta_deg].itertuples():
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


def reported_rows(headline: pd.DataFrame, speed: float | None = None) -> pd.DataFrame:
    """The headline rows the report states (all but the alpha pass), of one speed if given."""
    keep = headline["group"] != "alpha_pass"
    if speed is not None:
        keep &= headline["speed_m_s"] == speed
    return headline[keep]


def headline_wide(headline: pd.DataFrame, speed: float) -> pd.DataFrame:
    """One row per radius: basic, each compensation method with its verdict, the source's."""
    rows = []
    for radius, g in reported_rows(headline, speed).groupby("radius_m"):
        row = {"R (m)": radius, "set": "held out" if (g["group"] == "heldout").any()
               else "fit radii"}
        row["basic, ours (%)"] = _first(g, "algorithm", "basic", "error_pct")
        row["basic, source (%)"] = _first(g, "algorithm", "basic", "source_error_pct")
        for algorithm in compensated_algorithms(g["algorithm"]):
            one = g[g["algorithm"] == algorithm].iloc[0]
            row[f"{algorithm}, ours (%)"] = one["error_pct"]
            row[f"{algorithm} verdict"] = one["verdict"]
        row["compensated, source (%)"] = g.loc[g["algorithm"] != "basic", "source_error_pct"].max()
        rows.append(row)
    return pd.DataFrame(rows)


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
        for algorithm in compensated_algorithms(g["algorithm"]):
            row[f"{algorithm}, ours (%)"] = _first(g, "algorithm", algorithm, "error_pct")
        row["compensated, source (%)"] = _first(theirs, "algorithm", "compensated", "error_pct")
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# The tables behind the 'why' and α sections


def why_table(samples: pd.DataFrame, coefficients: Coefficients, speed: float) -> pd.DataFrame:
    """At the smallest basic radius: position error vs radius error by angle, and the radius
    each method commands (Eq. 9 alone and with Eq. 14), as a reduction of R_target."""
    radius_m = smallest_basic_radius(samples, speed)
    basic = samples[(samples["group"] == "basic") & (samples["speed_m_s"] == speed)
                    & (samples["theta_deg"] > 0) & (samples["radius_m"] == radius_m)]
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


def radius_error_table(samples: pd.DataFrame, speed: float) -> pd.DataFrame:
    """R_sim − R_target by angle and algorithm at the smallest radius with a basic run."""
    radius_m = smallest_basic_radius(samples, speed)
    s = samples[(samples["speed_m_s"] == speed) & (samples["theta_deg"] > 0)
                & (samples["radius_m"] == radius_m) & (samples["group"] != "heldout")]
    table = s.pivot_table(index="theta_deg", columns="algorithm", values="radius_error_mm")
    return table.reset_index().rename(columns={"theta_deg": "θ (deg)"})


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
