"""Reading and writing coefficients.json, and checking it fits the run that asks for it."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from frtv_dart.compensation import Coefficients, MethodFit
from frtv_dart.params import ConfigError, RunParams, VehicleParams

COEFFICIENTS_FILE = "coefficients.json"


def read_coefficients(path: str | Path, key: str = "steering.coefficients") -> tuple[Coefficients, str]:
    """Parse a coefficients file; returns it and the sha256 of its bytes (raises ConfigError)."""
    path = Path(path)
    if path.is_dir():
        path = path / COEFFICIENTS_FILE
    try:
        raw = path.read_bytes()
        document = json.loads(raw)
        return Coefficients.from_dict(document), hashlib.sha256(raw).hexdigest()[:16]
    except FileNotFoundError:
        raise ConfigError(f"{key} must be an existing coefficients.json, got '{path}' "
                          "(no such file)") from None
    except (OSError, json.JSONDecodeError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{key} must be a coefficients.json written by stage=fit, got "
                          f"'{path}' ({exc})") from None


def method_for_run(coefficients: Coefficients, method: str, use_alpha: bool,
                   vehicle: VehicleParams, run: RunParams, path: str) -> MethodFit:
    """The method's fit, refused unless the file matches this vehicle, speed and law."""
    key = "steering.coefficients"
    if coefficients.vehicle != vehicle.name:
        raise ConfigError(f"{key} '{path}' was fitted for vehicle '{coefficients.vehicle}', "
                          f"not vehicle.name='{vehicle.name}'")
    if abs(coefficients.speed_m_s - run.speed_m_s) > 1e-9:
        raise ConfigError(f"{key} '{path}' was fitted at {coefficients.speed_m_s:g} m/s, not "
                          f"run.speed_m_s={run.speed_m_s:g}")
    if method not in coefficients.methods:
        raise ConfigError(f"steering.method must be one of {sorted(coefficients.methods)} (the "
                          f"methods in '{path}'), got '{method}'")
    fit = coefficients.methods[method]
    if use_alpha and fit.alpha is None:
        raise ConfigError(f"steering.use_alpha=true needs alpha in '{path}' (fit it with "
                          "fit.alpha_source), or set steering.use_alpha=false")
    return fit


def write_coefficients(path: Path, coefficients: Coefficients) -> None:
    """Write coefficients.json atomically."""
    from pipeline.files import write_json
    write_json(path, coefficients.to_dict())
