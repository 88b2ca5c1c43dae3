"""The application's config schema, registered with Hydra's ConfigStore.

The model's own parameter dataclasses are the schemas of their groups, so Hydra checks types
and unknown keys, and converting a node to its dataclass (``to_params``) checks ranges and
relations before any simulation starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from frtv_dart.compensation import METHODS
from frtv_dart.params import (ConfigError, GroundParams, RunParams, SimParams, VehicleParams,
                              _require, check_time_step)

from pathlib import Path

CONF_DIR = str(Path(__file__).resolve().parent.parent / "conf")
STAGES = ("simulate", "index", "fit", "report", "study")
STEERING_LAWS = ("basic", "compensated")


@dataclass
class SteeringConfig:
    """Which steering law drives the rows; the compensated one reads fitted coefficients."""

    law: str = "basic"
    coefficients: str | None = None
    method: str = "radius"
    use_alpha: bool = True

    def __post_init__(self) -> None:
        _require(self.law in STEERING_LAWS, "steering.law", self.law, " or ".join(STEERING_LAWS))
        _require(self.method in METHODS, "steering.method", self.method, " or ".join(METHODS))
        _require(isinstance(self.use_alpha, bool), "steering.use_alpha", self.use_alpha,
                 "true or false")
        if self.law == "compensated":
            _require(isinstance(self.coefficients, str) and self.coefficients != "",
                     "steering.coefficients", self.coefficients,
                     "the path of a coefficients.json (from stage=fit) for steering=compensated")


@dataclass
class FitConfig:
    """stage=fit: where the basic runs (or a table in the source's layout) and the
    alpha-pass runs are."""

    source: str | None = None
    alpha_source: str | None = None
    min_radii: int = 2

    def __post_init__(self) -> None:
        # fit.source is required only when the fit stage runs (see stages.fit.main).
        _require(isinstance(self.min_radii, int) and self.min_radii >= 2, "fit.min_radii",
                 self.min_radii, "an integer >= 2")


@dataclass
class ReportConfig:
    """stage=report: the study directory to report on."""

    source: str | None = None


@dataclass
class StudyConfig:
    """The whole study: basic sweep, fit, alpha pass, compensated sweep, report."""

    name: str = "source"
    radii_m: list[float] = field(default_factory=lambda: [30.0, 40.0, 50.0, 60.0])
    speeds_m_s: list[float] = field(default_factory=lambda: [0.7])
    heldout_radii_m: list[float] = field(default_factory=list)
    methods: list[str] = field(default_factory=lambda: ["source", "radius"])
    target_error_pct: float = 0.8
    aim_error_pct: float = 0.2
    heldout_target_error_pct: float = 1.0

    def __post_init__(self) -> None:
        _require(len(self.radii_m) >= 2 and all(isinstance(r, (int, float)) and r > 0
                                                 for r in self.radii_m),
                 "study.radii_m", list(self.radii_m), "two or more radii > 0 (m)")
        _require(len(self.speeds_m_s) >= 1 and all(isinstance(v, (int, float)) and v > 0
                                                    for v in self.speeds_m_s),
                 "study.speeds_m_s", list(self.speeds_m_s), "one or more speeds > 0 (m/s)")
        _require(all(isinstance(r, (int, float)) and r > 0 for r in self.heldout_radii_m),
                 "study.heldout_radii_m", list(self.heldout_radii_m), "radii > 0 (m)")
        _require(len(self.methods) >= 1 and all(m in METHODS for m in self.methods),
                 "study.methods", list(self.methods), f"a list of {' and '.join(METHODS)}")


@dataclass
class LogConfig:
    """Which log files a run writes, and at what rate."""

    mcap: bool = True
    rerun: bool = True
    rate_hz: float = 20.0

    def __post_init__(self) -> None:
        for key in ("mcap", "rerun"):
            _require(isinstance(getattr(self, key), bool), f"log.{key}", getattr(self, key),
                     "true or false")
        _require(isinstance(self.rate_hz, (int, float)) and not isinstance(self.rate_hz, bool)
                 and self.rate_hz > 0, "log.rate_hz", self.rate_hz, "a number > 0 (Hz)")


@dataclass
class IndexConfig:
    """stage=index: the sweep directory whose index to rebuild."""

    source: str | None = None


@dataclass
class AppConfig:
    """Root of the config tree."""

    stage: str = "simulate"
    resume: bool = True
    run: RunParams = field(default_factory=RunParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    ground: GroundParams = field(default_factory=GroundParams)
    sim: SimParams = field(default_factory=SimParams)
    steering: SteeringConfig = field(default_factory=SteeringConfig)
    log: LogConfig = field(default_factory=LogConfig)
    index: IndexConfig = field(default_factory=IndexConfig)
    fit: FitConfig = field(default_factory=FitConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    study: StudyConfig = field(default_factory=StudyConfig)


@dataclass
class RunSettings:
    """The plain, validated settings of one simulated turn."""

    vehicle: VehicleParams
    ground: GroundParams
    sim: SimParams
    run: RunParams
    steering: SteeringConfig
    log: LogConfig

    def __post_init__(self) -> None:
        check_time_step(self.vehicle, self.ground, self.sim)
        _require(self.log.rate_hz <= self.sim.output_rate_hz, "log.rate_hz", self.log.rate_hz,
                 f"<= sim.output_rate_hz={self.sim.output_rate_hz:g} (logs are drawn from the "
                 "trajectory)")


def register() -> None:
    """Put the schema in Hydra's ConfigStore (idempotent)."""
    ConfigStore.instance().store(name="app_schema", node=AppConfig)


def _format_number(value: Any) -> str:
    """30.0 -> '30', 0.70 -> '0.7': numbers as a person writes them in a folder name."""
    return f"{float(value):g}"


def steering_label(law: str, method: str = "radius", use_alpha: Any = True) -> str:
    """``basic``, ``comp-radius``, or ``comp-source-ab`` for the alpha pass (a, b alone)."""
    if law != "compensated":
        return law
    return f"comp-{method}" + ("" if str(use_alpha).lower() == "true" else "-ab")


def run_name(law: str, method: str, use_alpha: Any, direction: str, radius_m: Any,
             speed_m_s: Any, extra: str = "") -> str:
    """Folder name of a run: ``basic_right_r30_v0.7``, then any other overrides."""
    name = (f"{steering_label(law, method, use_alpha)}_{direction}"
            f"_r{_format_number(radius_m)}_v{_format_number(speed_m_s)}")
    extra = str(extra or "").replace("/", "-")
    return f"{name}_{extra}" if extra else name


def job_dir(stage: str, name: str) -> str:
    """Default output folder (under outputs/) of a job of this stage."""
    return f"runs/{name}" if stage == "simulate" else stage


def register_resolvers() -> None:
    """Resolvers the config files use (idempotent)."""
    if not OmegaConf.has_resolver("num"):
        OmegaConf.register_new_resolver("num", _format_number)
    if not OmegaConf.has_resolver("run_name"):
        OmegaConf.register_new_resolver("run_name", run_name)
    if not OmegaConf.has_resolver("job_dir"):
        OmegaConf.register_new_resolver("job_dir", job_dir)


def check_stage(cfg: DictConfig) -> str:
    """The stage to run, refused unless known."""
    stage = cfg.stage
    _require(stage in STAGES, "stage", stage, " or ".join(STAGES))
    return stage


def to_dataclass(cfg: DictConfig, key: str, cls):
    """One config node as its validated dataclass (raises ConfigError naming the setting)."""
    node = OmegaConf.to_container(cfg[key], resolve=True)
    try:
        return cls(**node)
    except TypeError as exc:
        raise ConfigError(f"{key}: {exc}") from None


def run_settings(cfg: DictConfig) -> RunSettings:
    """Convert the run's config nodes to validated dataclasses (raises ConfigError)."""
    def convert(key: str, cls):
        return to_dataclass(cfg, key, cls)

    return RunSettings(vehicle=convert("vehicle", VehicleParams),
                       ground=convert("ground", GroundParams),
                       sim=convert("sim", SimParams),
                       run=convert("run", RunParams),
                       steering=convert("steering", SteeringConfig),
                       log=convert("log", LogConfig))
