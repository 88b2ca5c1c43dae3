"""Simulate stage: one turn into the job's output directory, logged, resumable."""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import pandas as pd

from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.record import STATUS_FAILED, TRAJECTORY_COLUMNS, RunRecord
from frtv_dart.steering import BasicSteering, CompensatedSteering
from pipeline import coefficients_io, progress, runs
from pipeline.config import RunSettings
from pipeline.files import TMP_SUFFIX, write_csv, write_parquet
from pipeline.sinks import writer


class Prepared:
    """A run's settings with its steering law built and its config resolved, checked up front."""

    def __init__(self, settings: RunSettings) -> None:
        self.settings = settings
        steering = asdict(settings.steering)
        if settings.steering.law == "compensated":
            path = settings.steering.coefficients
            coefficients, sha = coefficients_io.read_coefficients(path)
            fit = coefficients_io.method_for_run(coefficients, settings.steering.method,
                                                 settings.steering.use_alpha, settings.vehicle,
                                                 settings.run, path)
            max_theta = max(fit.a.theta_deg) if fit.a.theta_deg else settings.run.max_heading_deg
            self.law = CompensatedSteering(settings.vehicle, settings.run, fit,
                                           settings.steering.use_alpha, max_theta_deg=max_theta)
            # The values driven with, so that resume and the alpha fit see a changed file.
            steering.update(coefficients_sha=sha, a=fit.a.coefficients, b=fit.b.coefficients,
                            alpha=fit.alpha.coefficients if fit.alpha else None)
        else:
            self.law = BasicSteering(settings.vehicle, settings.run)
            steering.update(coefficients=None, method=None, use_alpha=None)
        self.config = {"vehicle": asdict(settings.vehicle), "ground": asdict(settings.ground),
                       "sim": asdict(settings.sim), "run": asdict(settings.run),
                       "steering": steering, "log": asdict(settings.log)}


def record_config(settings: RunSettings) -> dict:
    """The resolved config a run's record carries (what its identity hash is taken of)."""
    return Prepared(settings).config


def run_simulation(settings: RunSettings, progress_cb=None,
                   prepared: Prepared | None = None) -> RunRecord:
    """Simulate the configured turn (pure: no files). A model failure becomes a failed record."""
    # Imported here, not at the top: checking a command's settings (Prepared) must not pay for
    # loading DART and the compiled force element, the largest imports of a run.
    from frtv_dart.simulate import simulate

    prepared = prepared or Prepared(settings)
    config = prepared.config
    start = time.perf_counter()
    try:
        record = simulate(settings.vehicle, settings.ground, settings.sim, settings.run,
                          prepared.law, steering_config=config["steering"],
                          progress=progress_cb)
    except Exception as exc:  # a broken run must not stop the sweep it belongs to
        return RunRecord(config=config, status=STATUS_FAILED,
                         reason=f"{type(exc).__name__}: {exc}", sim_time_s=0.0,
                         wall_s=time.perf_counter() - start, steps=0,
                         trajectory=pd.DataFrame(columns=TRAJECTORY_COLUMNS),
                         samples=pd.DataFrame(columns=SAMPLE_COLUMNS))
    record.config = config
    return record


def clear_outputs(out_dir: Path) -> None:
    """Remove a previous run's outputs, summary first, so no mix of old and new can look whole,
    and the temporary files of a run that was killed while writing."""
    for name in (runs.SUMMARY_FILE,) + runs.OUTPUT_FILES:
        (out_dir / name).unlink(missing_ok=True)
    for stale in out_dir.glob(f".*{TMP_SUFFIX}"):
        stale.unlink(missing_ok=True)


def write_run(record: RunRecord, out_dir: Path, log) -> None:
    """Write a run's files; summary.json goes last, so its presence marks a whole run.

    The tables are written here; the logs and then the summary by ``writer.finish``, in the
    log-writer process when this command started one (``writer.drain`` waits for it)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {"trajectory": runs.TRAJECTORY_FILE, "samples": runs.SAMPLES_FILE}
    write_parquet(out_dir / runs.TRAJECTORY_FILE, record.trajectory)
    write_csv(out_dir / runs.SAMPLES_FILE, record.samples)
    writer.finish(record, out_dir, log, files)


def main(settings: RunSettings, out_dir: Path, resume: bool = True) -> RunRecord:
    """Run the stage: skip a complete identical run, else simulate, write, print one line."""
    head = progress.prefix()
    prepared = Prepared(settings)
    expected = runs.config_hash(prepared.config)
    if resume and runs.is_complete(out_dir, expected):
        record = runs.load_run(out_dir, with_trajectory=False)
        progress.say(f"{head}{out_dir.name}: skipped, complete with the same config "
                     f"({record.status})")
        return record
    clear_outputs(out_dir)
    record = run_simulation(settings, progress.RunProgress(out_dir.name, settings.run.max_heading_deg),
                            prepared)
    write_run(record, out_dir, settings.log)
    progress.say(f"{head}{out_dir.name}: {record.summary_line()}")
    return record
