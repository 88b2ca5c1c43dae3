"""Simulate stage: one turn into the job's output folder, logged, resumable, never half-written."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import hydra.utils
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.params import ConfigError
from frtv_dart.record import STATUS_FAILED, RunRecord, trajectory_columns
from frtv_dart.steering import LAWS
from pipeline import coefficients as coefficients_io
from pipeline import progress
from pipeline.config import RunSettings, run_settings
from pipeline.outputs import job_output_dir, not_a_study, writable_folder
from pipeline.rundir import RunFolder, logged, run_identity

log = logging.getLogger("frtv")


@dataclass
class SimulateJob:
    """A checked turn: its settings, its steering law, its sinks and its identity."""

    settings: RunSettings
    law: object
    config: dict
    coefficients: dict | None
    sinks: dict
    identity: str
    resume: bool

    def run(self, out_dir: Path) -> dict:
        """Skip a verified run of the same identity, else simulate and write it."""
        return execute(out_dir, self.identity, self.resume, self.sinks,
                       self.settings.log.rate_hz, {"coefficients": self.coefficients},
                       lambda: simulate_turn(self, progress.RunProgress(
                           out_dir.name, self.settings.run.max_theta_deg)))


def execute(out_dir: Path, identity: str, resume: bool, sinks: dict, rate_hz: float | None,
            extra: dict, simulate_run) -> dict:
    """A run job's life: under the folder's lock, skip a verified run of the same identity,
    else clear the folder, ``simulate_run()`` (a RunRecord) and write it."""
    folder = RunFolder(out_dir)
    sweep_dir, job_index = _sweep_position()
    progress.stop_with_launcher(progress.launcher_pid(sweep_dir))
    with folder.lock():
        if resume and folder.is_current(identity, logged(sinks, rate_hz)):
            summary = folder.read_summary()
            line = f"{out_dir.name}: skipped, complete with the same config and code " \
                   f"({summary['status']})"
            log.info(progress.job_line(sweep_dir, job_index, line))
            return outcome(out_dir, summary)
        folder.clear()
        started = time.time_ns()
        record = simulate_run()
        try:
            summary = folder.write(record, identity, sinks, rate_hz, started, extra=extra)
        except OSError as exc:
            log.error(progress.job_line(sweep_dir, job_index,
                                        f"{out_dir.name}: could not be written: {exc}"))
            raise
    log.info(progress.job_line(sweep_dir, job_index, f"{out_dir.name}: {record.summary_line()}"))
    return outcome(out_dir, summary)


def outcome(out_dir: Path, summary: dict) -> dict:
    """What a simulate job returns to its launcher (small, picklable)."""
    return {"folder": str(Path(out_dir).resolve()), "name": Path(out_dir).name,
            "run_id": summary["run_id"], "status": summary["status"],
            "reason": summary.get("reason", "")}


def _sweep_position() -> tuple[Path | None, int | None]:
    """This job's sweep folder and index, when it runs in a sweep."""
    try:
        hc = HydraConfig.get()
    except ValueError:
        return None, None
    if str(hc.mode) != "RunMode.MULTIRUN":
        return None, None
    return Path(hc.sweep.dir), int(hc.job.num)


def simulate_turn(job: SimulateJob, progress_cb=None) -> RunRecord:
    """Simulate the configured turn (no files). A model failure becomes a failed record."""
    # Imported here: checking a command's settings must not pay for loading DART and the
    # compiled force element, the largest imports of a run.
    from frtv_dart.simulate import simulate

    s = job.settings
    start = time.perf_counter()
    try:
        record = simulate(s.vehicle, s.ground, s.sim, s.run, job.law,
                          steering_config=job.config["steering"], progress=progress_cb)
    except Exception as exc:  # a broken run must not stop the sweep it belongs to
        return RunRecord(config=job.config, status=STATUS_FAILED,
                         reason=f"{type(exc).__name__}: {exc}", sim_time_s=0.0,
                         wall_s=time.perf_counter() - start, steps=0,
                         trajectory=pd.DataFrame(columns=trajectory_columns(s.vehicle.n_rows)),
                         samples=pd.DataFrame(columns=SAMPLE_COLUMNS))
    record.config = job.config
    return record


def build_law(settings: RunSettings) -> tuple[object, dict, dict | None]:
    """The steering law of the settings, its plain description, and where its coefficients
    came from (path and SHA-256 of the file)."""
    steering = settings.steering
    cls = LAWS[steering.law]
    if steering.law != "compensated":
        return cls(settings.vehicle, settings.run), {"law": steering.law}, None
    path = steering.coefficients
    coefficients, sha256 = coefficients_io.read_coefficients(path)
    compensation = coefficients_io.compensation_for_run(coefficients, steering.use_alpha,
                                                        settings.vehicle, settings.run, path)
    max_theta = coefficients_io.fitted_range_deg(compensation, settings.run.max_theta_deg)
    law = cls(settings.vehicle, settings.run, compensation, steering.use_alpha,
              max_theta_deg=max_theta)
    # The values driven with, not the file (its path or bytes): the run's identity changes
    # exactly when the law it drives does.
    description = {"law": "compensated", "use_alpha": steering.use_alpha,
                   "a": compensation.a.coefficients,
                   "b": compensation.b.coefficients,
                   "alpha": compensation.alpha.coefficients
                   if steering.use_alpha and compensation.alpha else None,
                   "fitted_theta_max_deg": max_theta}
    return law, description, {"path": str(Path(path).resolve()), "sha256": sha256}


def build_sinks(cfg: DictConfig) -> dict:
    """The configured sinks, instantiated (raises ConfigError naming a bad one)."""
    sinks = {}
    for name, node in (cfg.log.get("sinks") or {}).items():
        key = f"log.sinks.{name}"
        try:
            sink = hydra.utils.instantiate(node)
        except Exception as exc:  # Hydra's reason, or the import error behind it
            why = " ".join(str(exc.__cause__ or exc).split())
            raise ConfigError(f"{key} must name a sink class, got "
                              f"{OmegaConf.to_container(node)} ({why})") from None
        if not (isinstance(getattr(sink, "filename", None), str) and callable(
                getattr(sink, "write", None))):
            raise ConfigError(f"{key} must be a sink (a filename and write(record, stream, "
                              f"context)), got {type(sink).__name__}")
        sinks[name] = sink
    names = [s.filename for s in sinks.values()]
    if len(set(names)) != len(names):
        raise ConfigError(f"log.sinks must write distinct files, got {names}")
    return sinks


def prepare(cfg: DictConfig) -> SimulateJob:
    """Check everything a turn needs, short of running it (raises ConfigError)."""
    settings = run_settings(cfg)
    law, steering, coefficients = build_law(settings)
    config = {**settings.physics(), "steering": steering}
    sinks = build_sinks(cfg)
    writable_folder(job_output_dir(cfg))
    not_a_study(job_output_dir(cfg), "hydra.run.dir")
    return SimulateJob(settings=settings, law=law, config=config,
                       coefficients=coefficients, sinks=sinks,
                       identity=run_identity(config), resume=bool(cfg.resume))
