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

STAGES = ("simulate",)
STEERING_LAWS = ("basic",)


@dataclass
class SteeringConfig:
    """Which steering law drives the rows."""

    law: str = "basic"

    def __post_init__(self) -> None:
        _require(self.law in STEERING_LAWS, "steering.law", self.law, " or ".join(STEERING_LAWS))


@dataclass
class AppConfig:
    """Root of the config tree."""

    stage: str = "simulate"
    run: RunParams = field(default_factory=RunParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    ground: GroundParams = field(default_factory=GroundParams)
    sim: SimParams = field(default_factory=SimParams)
    steering: SteeringConfig = field(default_factory=SteeringConfig)


@dataclass
class RunSettings:
    """The plain, validated settings of one simulated turn."""

    vehicle: VehicleParams
    ground: GroundParams
    sim: SimParams
    run: RunParams
    steering: SteeringConfig


def register() -> None:
    """Put the schema in Hydra's ConfigStore (idempotent)."""
    ConfigStore.instance().store(name="app_schema", node=AppConfig)


def _format_number(value: Any) -> str:
    """30.0 -> '30', 0.70 -> '0.7': numbers as a person writes them in a folder name."""
    return f"{float(value):g}"


def register_resolvers() -> None:
    """Resolvers the config files use (idempotent)."""
    if not OmegaConf.has_resolver("num"):
        OmegaConf.register_new_resolver("num", _format_number)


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
                       steering=convert("steering", SteeringConfig))
