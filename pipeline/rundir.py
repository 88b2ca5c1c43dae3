"""A run folder: the one writer of a run's files, and the reader that trusts only verified ones.

A run's identity is a hash of its full resolved config and of the code version; two runs of the
same identity are the same run. The folder holds ``trajectory.parquet``, ``samples.csv``, one
file per configured sink and, written last, ``summary.json``, which records the identity and
every file's size and SHA-256. A folder is complete only when its summary verifies: every file
present with the recorded size and hash. One process writes a folder at a time (an exclusive
lock on ``.lock``); a second writer of the same run waits for the first and then finds it
complete.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import logging
import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterator

import pandas as pd

from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.record import STATUS_COMPLETED, STATUS_FAILED, STATUS_TIME_LIMIT, RunRecord
from pipeline import files
from pipeline.sinks.base import RunContext, Sink

log = logging.getLogger("frtv")

TRAJECTORY_FILE = "trajectory.parquet"
SAMPLES_FILE = "samples.csv"
ROUTE_SAMPLES_FILE = "route_samples.parquet"
SUMMARY_FILE = "summary.json"
LOCK_FILE = ".lock"
SUMMARY_FORMAT = "frtv-dart/run"
FINISHED = (STATUS_COMPLETED, STATUS_TIME_LIMIT)
# What decides a run's files: the model and the writers of its files.
CODE_PACKAGES = ("frtv_dart", "pipeline.sinks")
CODE_MODULES = ("pipeline.rundir", "pipeline.files")
VERSIONED = ("dartpy", "numpy", "numba", "pandas", "pyarrow", "mcap", "rerun-sdk")


class RunFolderError(ValueError):
    """A run folder is missing, truncated, corrupt or of another run; the message names it."""


def _sources() -> list[Path]:
    import importlib.util
    found = []
    for package in CODE_PACKAGES:
        spec = importlib.util.find_spec(package)
        root = Path(next(iter(spec.submodule_search_locations)))
        found += sorted(root.rglob("*.py"))
    for module in CODE_MODULES:
        found.append(Path(importlib.util.find_spec(module).origin))
    return found


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of the source of the model and of the run's writers, and of the versions of the
    libraries that decide a run's numbers and files (computed once per process)."""
    from importlib import metadata
    h = hashlib.sha256()
    for path in _sources():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    for package in VERSIONED:
        try:
            h.update(f"{package}={metadata.version(package)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{package}=none".encode())
    return h.hexdigest()[:16]


def config_hash(config: dict) -> str:
    """A stable hash of a resolved config (sorted-key JSON)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_identity(config: dict) -> str:
    """The identity of a run: its resolved config and the code version, hashed."""
    return hashlib.sha256(f"{config_hash(config)}:{code_version()}".encode()).hexdigest()[:16]


def versions() -> dict[str, str]:
    """Versions of what decides a run's numbers and files, for summary.json."""
    from importlib import metadata
    out = {}
    for package in ("frtv-dart",) + VERSIONED:
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out


def _finite(value):
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


@dataclass
class LoadedRun:
    """A verified run folder read back: its record, identity and files."""

    folder: Path
    record: RunRecord
    summary: dict

    @property
    def run_id(self) -> str:
        return self.summary["run_id"]


class RunFolder:
    """One run's folder on disk."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    # ---------------------------------------------------------------------------- locking
    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder's exclusive lock; wait (saying so once) while another process
        writes the same run. The lock goes with the process, however it ends."""
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                log.info(f"{self.path.name}: waiting for another process writing this run")
                fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)

    # ---------------------------------------------------------------------------- reading
    def read_summary(self) -> dict:
        """summary.json (raises RunFolderError naming the file)."""
        path = self.path / SUMMARY_FILE
        try:
            summary = json.loads(path.read_text())
        except FileNotFoundError:
            raise RunFolderError(f"{path}: missing (the run never finished)") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise RunFolderError(f"{path}: unreadable ({exc})") from None
        if not isinstance(summary, dict) or summary.get("format") != SUMMARY_FORMAT:
            raise RunFolderError(f"{path}: not a run summary of this version of frtv-dart")
        return summary

    def verify(self, identity: str | None = None) -> dict:
        """The summary, once every file it lists has its recorded size and SHA-256 (and the
        run is ``identity`` when given); raises RunFolderError naming what is wrong."""
        summary = self.read_summary()
        if identity is not None and summary.get("run_id") != identity:
            raise RunFolderError(f"{self.path}: holds another run (identity "
                                 f"{summary.get('run_id')}, expected {identity})")
        entries = summary.get("files")
        if not isinstance(entries, dict):
            raise RunFolderError(f"{self.path / SUMMARY_FILE}: lists no files")
        for kind, entry in entries.items():
            path = self.path / str(entry.get("name", ""))
            try:
                digest = files.digest_of(path)
            except OSError:
                raise RunFolderError(f"{path}: missing ({kind} file of the run)") from None
            if (digest.size, digest.sha256) != (entry.get("size"), entry.get("sha256")):
                raise RunFolderError(f"{path}: does not match its summary (size {digest.size}, "
                                     f"expected {entry.get('size')}: truncated or changed)")
        return summary

    def is_current(self, identity: str, log: dict | None = None) -> bool:
        """Whether the folder holds a finished, verified run of this identity (logged as
        ``log`` says, when given: see ``logged``)."""
        try:
            summary = self.verify(identity)
        except RunFolderError:
            return False
        return summary.get("status") in FINISHED and (log is None or summary.get("log") == log)

    def load(self, with_trajectory: bool = True) -> LoadedRun:
        """The verified run as its RunRecord (raises RunFolderError naming the bad file)."""
        summary = self.verify()
        try:
            samples = pd.read_csv(self.path / SAMPLES_FILE)
        except Exception as exc:  # pandas raises many kinds for a damaged file
            raise RunFolderError(f"{self.path / SAMPLES_FILE}: unreadable ({exc})") from None
        if list(samples.columns) != SAMPLE_COLUMNS:
            raise RunFolderError(f"{self.path / SAMPLES_FILE}: columns {list(samples.columns)} "
                                 f"are not {SAMPLE_COLUMNS}")
        trajectory = pd.DataFrame()
        if with_trajectory:
            try:
                trajectory = pd.read_parquet(self.path / TRAJECTORY_FILE)
            except Exception as exc:
                raise RunFolderError(f"{self.path / TRAJECTORY_FILE}: unreadable "
                                     f"({exc})") from None
        route_samples = None
        if "route_samples" in summary.get("files", {}):
            try:
                route_samples = pd.read_parquet(self.path / ROUTE_SAMPLES_FILE)
            except Exception as exc:
                raise RunFolderError(f"{self.path / ROUTE_SAMPLES_FILE}: unreadable "
                                     f"({exc})") from None
        try:
            record = RunRecord(config=summary["config"], status=summary["status"],
                               reason=summary.get("reason", ""),
                               sim_time_s=summary["sim_time_s"], wall_s=summary["wall_s"],
                               steps=summary["steps"], trajectory=trajectory, samples=samples,
                               route_samples=route_samples,
                               route_metrics=summary.get("route_metrics"))
        except KeyError as exc:
            raise RunFolderError(f"{self.path / SUMMARY_FILE}: lacks {exc}") from None
        return LoadedRun(folder=self.path, record=record, summary=summary)

    # ---------------------------------------------------------------------------- writing
    def clear(self) -> None:
        """Remove a previous run's outputs, summary first so that no mix of old and new can
        look whole, and temporary files left by writers that died (call under the lock)."""
        (self.path / SUMMARY_FILE).unlink(missing_ok=True)
        for entry in self.path.iterdir() if self.path.is_dir() else []:
            if entry.is_file() and (files.is_temporary(entry) or entry.name in (
                    TRAJECTORY_FILE, SAMPLES_FILE, ROUTE_SAMPLES_FILE)
                    or entry.suffix in (".mcap", ".rrd")):
                entry.unlink(missing_ok=True)

    def write(self, record: RunRecord, identity: str, sinks: dict[str, Sink],
              rate_hz: float | None, started_unix_ns: int, extra: dict | None = None) -> dict:
        """Write the run (call under the lock): tables, then each sink's file, then summary.json
        with every file's size and hash. A failed run gets its tables and summary only.
        Any write error propagates, leaving no summary: the folder is then incomplete."""
        self.path.mkdir(parents=True, exist_ok=True)
        entries: dict[str, dict] = {}
        metadata = {"frtv.run_id": identity, "frtv.config_hash": config_hash(record.config),
                    "frtv.code_version": code_version(), "frtv.units": json.dumps(UNITS)}
        digest = files.write_parquet(self.path / TRAJECTORY_FILE, record.trajectory, metadata)
        entries["trajectory"] = {"name": TRAJECTORY_FILE, **digest.to_dict()}
        digest = files.write_csv(self.path / SAMPLES_FILE, record.samples)
        entries["samples"] = {"name": SAMPLES_FILE, **digest.to_dict()}
        if record.route_samples is not None:
            digest = files.write_parquet(self.path / ROUTE_SAMPLES_FILE, record.route_samples,
                                         metadata)
            entries["route_samples"] = {"name": ROUTE_SAMPLES_FILE, **digest.to_dict()}
        start = time.perf_counter()
        if record.status != STATUS_FAILED:
            context = RunContext(run_id=identity, folder=str(self.path.resolve()),
                                 name=self.path.name, rate_hz=rate_hz,
                                 started_unix_ns=started_unix_ns)
            for kind, sink in sinks.items():
                with files.atomic_stream(self.path / sink.filename) as stream:
                    sink.write(record, stream, context)
                entries[kind] = {"name": sink.filename, **stream.digest().to_dict()}
        log_wall_s = time.perf_counter() - start
        summary = {**summary_of(record, identity, entries, log_wall_s, started_unix_ns),
                   "log": logged(sinks, rate_hz), **(extra or {})}
        files.write_json(self.path / SUMMARY_FILE, summary)
        return summary


# Units of the trajectory's columns, stored in its Parquet metadata.
UNITS = {"t_s": "s", "x_m": "m", "y_m": "m", "z_m": "m", "heading_deg": "deg",
         "roll_deg": "deg", "pitch_deg": "deg", "speed_m_s": "m/s", "yaw_rate_deg_s": "deg/s",
         "theta_deg": "deg (swept about the ideal centre)", "qx": "1", "qy": "1", "qz": "1",
         "qw": "1", "row_<i>_cmd_rad_s": "rad/s", "row_<i>_actual_rad_s": "rad/s",
         "row_<i>_torque_n_m": "N m"}


def logged(sinks: dict[str, Sink], rate_hz: float | None) -> dict:
    """How a run was asked to be logged (its sinks' files and rate), as its summary keeps it:
    a run resumed with other sinks or another rate is written again, its physics unchanged."""
    return {"sinks": {kind: sink.filename for kind, sink in sorted(sinks.items())},
            "rate_hz": rate_hz}


def summary_of(record: RunRecord, identity: str, entries: dict, log_wall_s: float,
               started_unix_ns: int) -> dict:
    """What summary.json holds for a run."""
    samples = record.samples
    return {
        "format": SUMMARY_FORMAT,
        "run_id": identity,
        "config_hash": config_hash(record.config),
        "code_version": code_version(),
        "status": record.status,
        "reason": record.reason,
        "started_at": datetime.fromtimestamp(started_unix_ns / 1e9, timezone.utc).isoformat(),
        "sim_time_s": record.sim_time_s,
        "wall_s": record.wall_s,
        "log_wall_s": log_wall_s,
        "steps": record.steps,
        "error_mm": {f"{t:g}": _finite(e) for t, e in zip(samples["theta_deg"],
                                                          samples["error_mm"])},
        "error_pct": {f"{t:g}": _finite(e) for t, e in zip(samples["theta_deg"],
                                                           samples["error_pct"])},
        "files": entries,
        **({"route_metrics": record.route_metrics} if record.route_metrics is not None else {}),
        "versions": versions(),
        "config": record.config,
    }
