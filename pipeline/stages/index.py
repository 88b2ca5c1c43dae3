"""Index stage: the runs of a folder as tidy tables, ``runs.parquet`` (and ``.csv``) with one
row per run and ``samples.parquet`` with one row per run and sampled angle (and, when route
runs are among them, ``route_segments.parquet`` with one row per route run and segment).

A sweep writes its index at its end from exactly the runs it made or reused; ``stage=index``
rebuilds it from every run folder below ``index.source``. Only verified runs (every file
matching its summary) are indexed as finished; the others are listed as ``incomplete`` with
the reason.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from pipeline import files
from pipeline.config import existing_path
from pipeline.rundir import SUMMARY_FILE, TRAJECTORY_FILE, LoadedRun, RunFolder, RunFolderError

log = logging.getLogger("frtv")

RUNS_PARQUET = "runs.parquet"
RUNS_CSV = "runs.csv"
SAMPLES_PARQUET = "samples.parquet"
ROUTE_SEGMENTS_PARQUET = "route_segments.parquet"
SETTINGS = {  # column: (group, key) of the run's config
    "law": ("steering", "law"), "use_alpha": ("steering", "use_alpha"),
    "direction": ("run", "direction"), "radius_m": ("run", "radius_m"),
    "speed_m_s": ("run", "speed_m_s"), "initial_heading_deg": ("run", "initial_heading_deg"),
    "max_theta_deg": ("run", "max_theta_deg"), "dt_s": ("sim", "dt_s"),
    "ground": ("ground", "name"), "vehicle": ("vehicle", "name"),
    "contact_length_m": ("vehicle", "track_contact_length_m"),
    "com_forward_m": ("vehicle", "com_forward_m"),
    "route": ("route", "name"), "driver": ("drive", "driver"),
}
# A route run's summary figures (summary.json's route_metrics) in its row.
ROUTE_METRICS = ("rms_cross_track_m", "max_cross_track_m", "end_cross_track_m",
                 "max_heading_error_deg", "max_arc_error_pct", "distance_m", "route_length_m")


def run_row(loaded: LoadedRun, relative_to: Path) -> dict:
    """One run's row: identity, settings, status, last sampled error, times, file paths."""
    summary, config = loaded.summary, loaded.record.config
    rel = Path(loaded.folder).resolve().relative_to(Path(relative_to).resolve())
    row = {"run": str(rel), "run_id": summary["run_id"], "config_hash": summary["config_hash"],
           "code_version": summary["code_version"], "status": summary["status"],
           "reason": summary.get("reason", "")}
    for column, (group, key) in SETTINGS.items():
        row[column] = config.get(group, {}).get(key)
    if "drive" in config:  # a route run: its speed is the drive's
        row["speed_m_s"] = config["drive"]["speed_m_s"]
    metrics = loaded.record.route_metrics or {}
    for key in ROUTE_METRICS if metrics else ():
        row[key] = metrics.get(key)
    samples = loaded.record.samples
    last = samples.iloc[-1] if len(samples) else None
    row["last_theta_deg"] = float(last["theta_deg"]) if last is not None else None
    row["last_error_mm"] = float(last["error_mm"]) if last is not None else None
    row["last_error_pct"] = float(last["error_pct"]) if last is not None else None
    for key in ("sim_time_s", "wall_s", "log_wall_s", "steps", "started_at"):
        row[key] = summary.get(key)
    for kind, entry in summary["files"].items():
        row[f"{kind}_path"] = str(rel / entry["name"])
    row["summary_path"] = str(rel / SUMMARY_FILE)
    return row


def samples_rows(loaded: LoadedRun, run: str) -> pd.DataFrame:
    """One run's samples in long form, with the run's identity in front."""
    s = loaded.record.samples.copy()
    s.insert(0, "run", run)
    s.insert(1, "run_id", loaded.summary["run_id"])
    return s


def segment_rows(loaded: LoadedRun, run: str) -> pd.DataFrame:
    """A route run's per-segment errors in long form, with the run's identity in front."""
    segments = pd.DataFrame((loaded.record.route_metrics or {}).get("segments", []))
    segments.insert(0, "run", run)
    segments.insert(1, "run_id", loaded.summary["run_id"])
    return segments


def tables(folders: list[Path], relative_to: Path,
           extra: dict[Path, dict] | None = None) -> tuple[pd.DataFrame, pd.DataFrame,
                                                          pd.DataFrame]:
    """The runs table, the long samples table and the long route-segments table of these run
    folders (``extra``: more columns per folder, e.g. the study step)."""
    rows, samples, segments = [], [], []
    for folder in folders:
        more = (extra or {}).get(Path(folder), {})
        try:
            loaded = RunFolder(folder).load(with_trajectory=False)
        except RunFolderError as exc:
            rel = str(Path(folder).resolve().relative_to(Path(relative_to).resolve()))
            rows.append({**more, "run": rel, "status": "incomplete", "reason": str(exc)})
            continue
        row = {**more, **run_row(loaded, relative_to)}
        rows.append(row)
        samples.append(samples_rows(loaded, row["run"]).assign(**more))
        if loaded.record.route_metrics:
            segments.append(segment_rows(loaded, row["run"]).assign(**more))
    runs = pd.DataFrame(rows)
    long = pd.concat(samples, ignore_index=True) if samples else pd.DataFrame()
    by_segment = pd.concat(segments, ignore_index=True) if segments else pd.DataFrame()
    return runs, long, by_segment


def write_tables(folder: Path, runs: pd.DataFrame, samples: pd.DataFrame,
                 segments: pd.DataFrame | None = None) -> None:
    """runs.parquet, runs.csv, samples.parquet (and route_segments.parquet when there are
    route runs) into ``folder``."""
    files.write_parquet(folder / RUNS_PARQUET, runs)
    files.write_csv(folder / RUNS_CSV, runs)
    files.write_parquet(folder / SAMPLES_PARQUET, samples)
    if segments is not None and len(segments):
        files.write_parquet(folder / ROUTE_SEGMENTS_PARQUET, segments)
    else:  # an earlier index's, of route runs these tables no longer hold
        (folder / ROUTE_SEGMENTS_PARQUET).unlink(missing_ok=True)


def write_index(sweep_dir: Path, folders: list[Path]) -> pd.DataFrame:
    """The index of a sweep's runs (each once, in the order given) written into the sweep."""
    unique = list(dict.fromkeys(Path(f).resolve() for f in folders))
    runs, samples, segments = tables(unique, sweep_dir)
    write_tables(sweep_dir, runs, samples, segments)
    return runs


def run_folders(root: Path) -> list[Path]:
    """Folders under ``root`` (itself included) that hold or held a run, sorted."""
    root = Path(root)
    found = {p.parent for name in (SUMMARY_FILE, TRAJECTORY_FILE) for p in root.rglob(name)}

    def hidden(folder: Path) -> bool:  # Hydra's and submitit's own folders
        return any(part.startswith(".") for part in folder.relative_to(root).parts)

    return sorted(f for f in found if not hidden(f))


def describe(table: pd.DataFrame, folder: Path) -> str:
    """One line on what an index holds."""
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    parts = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    return f"index: {len(table)} runs ({parts or 'none'}) -> {Path(folder) / RUNS_PARQUET}"


@dataclass
class IndexJob:
    source: Path

    def run(self, out_dir: Path) -> pd.DataFrame:
        table = write_index(self.source, run_folders(self.source))
        log.info(describe(table, self.source))
        return table


def prepare(cfg: DictConfig) -> IndexJob:
    source = existing_path(cfg.index.source, "index.source", "an existing sweep folder",
                           folder=True)
    from pipeline.outputs import not_a_study
    not_a_study(source, "index.source", "its runs.parquet and samples.parquet are the study's "
                f"tables; index one of its sweep folders (such as '{source / 'v0.7' / 'basic'}')")
    if not run_folders(source):
        from frtv_dart.params import ConfigError
        raise ConfigError(f"index.source must be a folder holding run folders, got '{source}' "
                          "(no run found)")
    return IndexJob(source=source)
