"""Index stage: one row per run of a sweep directory, as runs.parquet and runs.csv."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from frtv_dart.params import ConfigError
from pipeline import runs
from pipeline.files import write_csv, write_parquet

INDEX_PARQUET = "runs.parquet"
INDEX_CSV = "runs.csv"
PARAMETERS = {
    "law": ("steering", "law"),
    "direction": ("run", "direction"),
    "radius_m": ("run", "radius_m"),
    "speed_m_s": ("run", "speed_m_s"),
    "initial_heading_deg": ("run", "initial_heading_deg"),
    "max_heading_deg": ("run", "max_heading_deg"),
    "dt_s": ("sim", "dt_s"),
    "ground": ("ground", "name"),
    "vehicle": ("vehicle", "name"),
}


def index_rows(sweep_dir: Path) -> pd.DataFrame:
    """One row per run folder: parameters, status, error at each theta, times, file paths."""
    rows = []
    for folder in runs.run_folders(sweep_dir):
        rel = str(folder.relative_to(sweep_dir)) if folder != sweep_dir else "."
        try:
            summary = runs.read_summary(folder)
        except runs.RunFolderError as exc:
            rows.append({"run": rel, "status": "incomplete", "reason": str(exc)})
            continue
        row = {"run": rel, "status": summary.get("status"), "reason": summary.get("reason", "")}
        config = summary.get("config", {})
        for column, (group, key) in PARAMETERS.items():
            row[column] = config.get(group, {}).get(key)
        for theta, value in summary.get("error_mm", {}).items():
            row[f"error_mm_{theta}"] = value
        for theta, value in summary.get("error_pct", {}).items():
            row[f"error_pct_{theta}"] = value
        row["sim_time_s"] = summary.get("sim_time_s")
        row["wall_s"] = summary.get("wall_s")
        row["log_wall_s"] = summary.get("log_wall_s")
        row["config_hash"] = summary.get("config_hash")
        for kind, name in summary.get("files", {}).items():
            row[f"{kind}_path"] = str(Path(rel) / name)
        row["summary_path"] = str(Path(rel) / runs.SUMMARY_FILE)
        rows.append(row)
    return pd.DataFrame(rows)


def build_index(sweep_dir: Path) -> pd.DataFrame:
    """Write runs.parquet and runs.csv into the sweep directory and return the table."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise ConfigError(f"index.source must be an existing sweep directory, got '{sweep_dir}'")
    table = index_rows(sweep_dir)
    write_parquet(sweep_dir / INDEX_PARQUET, table)
    write_csv(sweep_dir / INDEX_CSV, table)
    return table


def describe(table: pd.DataFrame, sweep_dir: Path) -> str:
    """One line on what the index holds."""
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    parts = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    return f"index: {len(table)} runs ({parts or 'none'}) -> {Path(sweep_dir) / INDEX_PARQUET}"


def main(source: str | None) -> pd.DataFrame:
    """Rebuild the index of a sweep directory on demand."""
    if not source:
        raise ConfigError("index.source must be a sweep directory, got None")
    table = build_index(Path(source))
    print(describe(table, Path(source)), flush=True)
    return table
