"""Route stage: drive one route (conf/route/) with one driver into the job's output folder.

The run folder is a run's (``pipeline.rundir``) plus ``route_samples.parquet``, the errors
along the route at every trajectory row; ``summary.json`` holds their summary
(``route_metrics``). The compensated drivers read coefficients fitted over the swept angles of
the route's arcs (``study=routes`` fits them to 180 deg).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from frtv_dart.ground import ground_params
from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.params import ConfigError, RunParams, SimParams, VehicleParams
from frtv_dart.record import STATUS_FAILED, RunRecord, trajectory_columns
from frtv_dart.routes import COMPENSATED, DriveParams, RouteParams, RouteTask
from pipeline import coefficients as coefficients_io
from pipeline import progress
from pipeline.config import DriveConfig, LogConfig, RouteConfig, to_dataclass
from pipeline.outputs import job_output_dir, not_a_study, writable_folder
from pipeline.rundir import run_identity
from pipeline.stages.simulate import build_sinks, execute

log = logging.getLogger("frtv")


@dataclass
class RouteJob:
    """A checked route run: its parameters, the compensation, its sinks and identity."""

    vehicle: VehicleParams
    ground: object
    sim: SimParams
    route: RouteParams
    drive: DriveParams
    compensation: object
    max_theta_deg: float
    use_alpha: bool
    config: dict
    coefficients: dict | None
    sinks: dict
    log: LogConfig
    identity: str
    resume: bool

    def run(self, out_dir: Path) -> dict:
        return execute(out_dir, self.identity, self.resume, self.sinks, self.log.rate_hz,
                       {"coefficients": self.coefficients}, lambda: self.simulate(out_dir.name))

    def simulate(self, label: str = "route") -> RunRecord:
        """Drive the route (no files). A model failure becomes a failed record."""
        from frtv_dart.simulate import simulate_route

        task = RouteTask(self.vehicle, self.route, self.drive, self.compensation,
                         self.max_theta_deg, self.use_alpha)
        start = time.perf_counter()
        try:
            record = simulate_route(self.vehicle, self.ground, self.sim, task,
                                    progress=progress.RouteProgress(label, task))
        except Exception as exc:  # a broken run must not stop the sweep it belongs to
            return RunRecord(config=self.config, status=STATUS_FAILED,
                             reason=f"{type(exc).__name__}: {exc}", sim_time_s=0.0,
                             wall_s=time.perf_counter() - start, steps=0,
                             trajectory=pd.DataFrame(
                                 columns=trajectory_columns(self.vehicle.n_rows)),
                             samples=pd.DataFrame(columns=SAMPLE_COLUMNS))
        record.config = self.config
        return record


def _compensation(drive: DriveConfig, vehicle: VehicleParams, route: RouteParams):
    """The compensation the driver needs, checked against this vehicle, speed and every arc of
    the route; the end of its fitted range; and where it came from."""
    if drive.driver not in COMPENSATED:
        return None, 360.0, None, None
    path = drive.coefficients
    coefficients, sha256 = coefficients_io.read_coefficients(path, key="drive.coefficients")
    compensation = coefficients.compensation
    max_theta = coefficients_io.fitted_range_deg(compensation, 360.0)
    for k, seg in enumerate(route.segments):
        if seg.kind != "arc":
            continue
        turn = RunParams(radius_m=seg.radius_m, speed_m_s=drive.speed_m_s,
                         max_theta_deg=min(seg.angle_deg, 359.0), direction=seg.direction)
        coefficients_io.compensation_for_run(
            coefficients, drive.use_alpha, vehicle, turn, path, key="drive.coefficients",
            speed_key="drive.speed_m_s", radius_key=f"route.segments[{k}].radius_m",
            alpha_key="drive.use_alpha")
        if seg.angle_deg > max_theta + 1e-9:
            log.warning(f"drive.coefficients '{path}' were fitted up to {max_theta:g} deg; "
                        f"route.segments[{k}] sweeps {seg.angle_deg:g} deg, beyond which the "
                        "compensation holds its last values (fit over the route's angles: "
                        "study=routes)")
    description = {"a": compensation.a.coefficients, "b": compensation.b.coefficients,
                   "alpha": compensation.alpha.coefficients
                   if drive.use_alpha and compensation.alpha else None,
                   "fitted_theta_max_deg": max_theta}
    return compensation, max_theta, description, {"path": str(Path(path).resolve()),
                                                  "sha256": sha256}


def prepare(cfg: DictConfig) -> RouteJob:
    """Check everything a route run needs, short of running it (raises ConfigError)."""
    vehicle = to_dataclass(cfg, "vehicle", VehicleParams)
    ground = to_dataclass(cfg, "ground", ground_params)
    sim = to_dataclass(cfg, "sim", SimParams)
    node = to_dataclass(cfg, "route", RouteConfig)
    route = RouteParams(name=node.name, segments=list(node.segments))
    route.check_for(vehicle)
    drive = to_dataclass(cfg, "drive", DriveConfig)
    log_config = to_dataclass(cfg, "log", LogConfig)
    from frtv_dart.params import resolve_sim_for
    sim = resolve_sim_for(vehicle, ground, sim, drive.effective_time_limit_s(route),
                          "drive.speed_m_s", drive.speed_m_s,
                          "raise drive.speed_m_s or sim.dt_s, or set drive.time_limit_s")
    if log_config.rate_hz is not None and log_config.rate_hz > sim.output_rate_hz:
        raise ConfigError(f"log.rate_hz must be <= sim.output_rate_hz={sim.output_rate_hz:g}, "
                          f"got {log_config.rate_hz!r}")
    compensation, max_theta, law, coefficients = _compensation(drive, vehicle, route)
    params = drive.params()
    config = {"vehicle": asdict(vehicle), "ground": asdict(ground), "sim": asdict(sim),
              "route": asdict(route), "drive": asdict(params),
              "steering": {"law": params.driver, "use_alpha": drive.use_alpha, **(law or {})}}
    sinks = build_sinks(cfg)
    writable_folder(job_output_dir(cfg))
    not_a_study(job_output_dir(cfg), "hydra.run.dir")
    return RouteJob(vehicle=vehicle, ground=ground, sim=sim, route=route, drive=params,
                    compensation=compensation, max_theta_deg=max_theta,
                    use_alpha=drive.use_alpha, config=config, coefficients=coefficients,
                    sinks=sinks, log=log_config, identity=run_identity(config),
                    resume=bool(cfg.resume))
