"""A run folder on disk: its files, whether it is complete, and reading it back as a RunRecord."""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from pathlib import Path

import pandas as pd

from frtv_dart.record import STATUS_COMPLETED, STATUS_TIME_LIMIT, RunRecord

TRAJECTORY_FILE = "trajectory.parquet"
SAMPLES_FILE = "samples.csv"
SUMMARY_FILE = "summary.json"
MCAP_FILE = "run.mcap"
RRD_FILE = "run.rrd"
OUTPUT_FILES = (TRAJECTORY_FILE, SAMPLES_FILE, MCAP_FILE, RRD_FILE, SUMMARY_FILE)
FINISHED = (STATUS_COMPLETED, STATUS_TIME_LIMIT)


class RunFolderError(ValueError):
    """A run folder is missing, truncated or corrupt; the message names the file."""


def config_hash(config: dict) -> str:
    """A stable hash of a resolved config (sorted-key JSON), the identity of a run."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def read_summary(run_dir: Path) -> dict:
    """summary.json of a run folder (raises RunFolderError naming the file)."""
    path = Path(run_dir) / SUMMARY_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RunFolderError(f"{path}: missing (the run never finished)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise RunFolderError(f"{path}: unreadable ({exc})") from None


def is_complete(run_dir: Path, expected_hash: str) -> bool:
    """True when the folder holds a finished run of exactly this config with all its files."""
    try:
        summary = read_summary(run_dir)
    except RunFolderError:
        return False
    if summary.get("config_hash") != expected_hash or summary.get("status") not in FINISHED:
        return False
    return all((Path(run_dir) / name).is_file() for name in summary.get("files", {}).values())


def load_run(run_dir: Path, with_trajectory: bool = True) -> RunRecord:
    """Read a run folder back into its RunRecord (raises RunFolderError naming the bad file)."""
    run_dir = Path(run_dir)
    summary = read_summary(run_dir)
    try:
        samples = pd.read_csv(run_dir / SAMPLES_FILE)
    except Exception as exc:  # pandas raises many kinds for a truncated file
        raise RunFolderError(f"{run_dir / SAMPLES_FILE}: unreadable ({exc})") from None
    trajectory = pd.DataFrame()
    if with_trajectory:
        try:
            trajectory = pd.read_parquet(run_dir / TRAJECTORY_FILE)
        except Exception as exc:
            raise RunFolderError(f"{run_dir / TRAJECTORY_FILE}: unreadable ({exc})") from None
    try:
        return RunRecord(config=summary["config"], status=summary["status"],
                         reason=summary.get("reason", ""), sim_time_s=summary["sim_time_s"],
                         wall_s=summary["wall_s"], steps=summary["steps"],
                         trajectory=trajectory, samples=samples)
    except KeyError as exc:
        raise RunFolderError(f"{run_dir / SUMMARY_FILE}: lacks {exc}") from None


def run_folders(root: Path) -> list[Path]:
    """Folders under ``root`` (itself included) that hold or held a run, sorted."""
    root = Path(root)
    found = {p.parent for name in (SUMMARY_FILE, TRAJECTORY_FILE, f".{SUMMARY_FILE}.partial")
             for p in root.rglob(name)}
    found |= {p.parent.parent for p in root.rglob(".hydra/overrides.yaml")
              if p.parent.parent != root}

    def hidden(folder: Path) -> bool:  # job folders of other stages, submitit's logs
        return any(part.startswith(".") for part in folder.relative_to(root).parts)

    return sorted(f for f in found if f == root or not hidden(f))


def load_runs(root: Path, with_trajectory: bool = False) -> tuple[list[RunRecord], list[str]]:
    """Every readable run under ``root``, and a warning per folder that could not be read."""
    records, problems = [], []
    for folder in run_folders(root):
        try:
            records.append(load_run(folder, with_trajectory))
        except RunFolderError as exc:
            problems.append(str(exc))
            warnings.warn(f"skipping run folder: {exc}", stacklevel=2)
    return records, problems


def summary_of(record: RunRecord, files: dict[str, str], log_wall_s: float) -> dict:
    """What summary.json holds for a run."""
    def finite(value: float):
        return value if math.isfinite(value) else None

    return {
        "status": record.status,
        "reason": record.reason,
        "sim_time_s": record.sim_time_s,
        "wall_s": record.wall_s,
        "log_wall_s": log_wall_s,
        "steps": record.steps,
        "error_mm": {f"{row.theta_deg:g}": finite(row.error_mm)
                     for row in record.samples.itertuples()},
        "error_pct": {f"{row.theta_deg:g}": finite(row.error_pct)
                      for row in record.samples.itertuples()},
        "files": files,
        "versions": versions(),
        "config_hash": config_hash(record.config),
        "config": record.config,
    }


def versions() -> dict[str, str]:
    """Versions of what decides a run's numbers, for summary.json."""
    from importlib import metadata
    out = {}
    for package in ("frtv-dart", "dartpy", "numpy", "numba"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out
