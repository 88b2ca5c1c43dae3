"""Simulate stage: one turn into the job's output directory."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

from frtv_dart.record import RunRecord
from frtv_dart.simulate import simulate
from frtv_dart.steering import BasicSteering
from pipeline.config import RunSettings
from pipeline.files import write_csv, write_json, write_parquet

TRAJECTORY_FILE = "trajectory.parquet"
SAMPLES_FILE = "samples.csv"
SUMMARY_FILE = "summary.json"


def make_steering(settings: RunSettings):
    """The steering law the settings name."""
    return BasicSteering(settings.vehicle, settings.run)


def run_simulation(settings: RunSettings) -> RunRecord:
    """Simulate the configured turn (pure: no files)."""
    return simulate(settings.vehicle, settings.ground, settings.sim, settings.run,
                    make_steering(settings), steering_config=asdict(settings.steering))


def summary_of(record: RunRecord) -> dict:
    """What summary.json holds for a run."""
    def finite(value: float):
        return value if math.isfinite(value) else None

    return {
        "status": record.status,
        "reason": record.reason,
        "sim_time_s": record.sim_time_s,
        "wall_s": record.wall_s,
        "steps": record.steps,
        "error_mm": {f"{row.theta_deg:g}": finite(row.error_mm)
                     for row in record.samples.itertuples()},
        "config": record.config,
    }


def write_run(record: RunRecord, out_dir: Path) -> None:
    """Write a run's files; summary.json goes last, so its presence marks a whole run."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_parquet(out_dir / TRAJECTORY_FILE, record.trajectory)
    write_csv(out_dir / SAMPLES_FILE, record.samples)
    write_json(out_dir / SUMMARY_FILE, summary_of(record))


def main(settings: RunSettings, out_dir: Path) -> RunRecord:
    """Run the stage: simulate, write, and print the one-line result."""
    record = run_simulation(settings)
    write_run(record, out_dir)
    print(record.summary_line(), flush=True)
    return record
