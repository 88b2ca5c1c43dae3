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

from frtv_dart.params import (ConfigError, GroundParams, RunParams, SimParams, VehicleParams,
                              _require)

STAGES = ("simulate", "index")
STEERING_LAWS = ("basic",)


@dataclass
class SteeringConfig:
    """Which steering law drives the rows."""

    law: str = "basic"

    def __post_init__(self) -> None:
        _require(self.law in STEERING_LAWS, "steering.law", self.law, " or ".join(STEERING_LAWS))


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
        _require(self.log.rate_hz <= self.sim.output_rate_hz, "log.rate_hz", self.log.rate_hz,
                 f"<= sim.output_rate_hz={self.sim.output_rate_hz:g} (logs are drawn from the "
                 "trajectory)")


def register() -> None:
    """Put the schema in Hydra's ConfigStore (idempotent)."""
    ConfigStore.instance().store(name="app_schema", node=AppConfig)


def _format_number(value: Any) -> str:
    """30.0 -> '30', 0.70 -> '0.7': numbers as a person writes them in a folder name."""
    return f"{float(value):g}"


def run_name(law: str, direction: str, radius_m: Any, speed_m_s: Any, extra: str = "") -> str:
    """Folder name of a run: ``basic_right_r30_v0.7``, then any other overrides."""
    name = f"{law}_{direction}_r{_format_number(radius_m)}_v{_format_number(speed_m_s)}"
    extra = str(extra or "").replace("/", "-")
    return f"{name}_{extra}" if extra else name


def register_resolvers() -> None:
    """Resolvers the config files use (idempotent)."""
    if not OmegaConf.has_resolver("num"):
        OmegaConf.register_new_resolver("num", _format_number)
    if not OmegaConf.has_resolver("run_name"):
        OmegaConf.register_new_resolver("run_name", run_name)


def check_stage(cfg: DictConfig) -> str:
    """The stage to run, refused unless known."""
    stage = cfg.stage
    _require(stage in STAGES, "stage", stage, " or ".join(STAGES))
    return stage


def run_settings(cfg: DictConfig) -> RunSettings:
    """Convert the run's config nodes to validated dataclasses (raises ConfigError)."""
    def convert(key: str, cls):
        node = OmegaConf.to_container(cfg[key], resolve=True)
        try:
            return cls(**node)
        except TypeError as exc:
            raise ConfigError(f"{key}: {exc}") from None

    return RunSettings(vehicle=convert("vehicle", VehicleParams),
                       ground=convert("ground", GroundParams),
                       sim=convert("sim", SimParams),
                       run=convert("run", RunParams),
                       steering=convert("steering", SteeringConfig),
                       log=convert("log", LogConfig))
