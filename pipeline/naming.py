"""Folder names of runs and jobs (Hydra resolvers), readable and never shared by two runs."""

from __future__ import annotations

import hashlib
import math
import re
from typing import Any

# Longest readable folder name; longer ones are cut and end in a hash of the whole name.
MAX_NAME_CHARS = 160
_AWKWARD = re.compile(r"[^A-Za-z0-9._+=-]+")


def format_number(value: Any) -> str:
    """A number as a person writes it, without losing a digit: 30.0 -> '30', 0.70 -> '0.7',
    30.0000001 -> '30.0000001' (the shortest text that reads back as the same float)."""
    number = float(value)
    if math.isfinite(number) and number == int(number) and abs(number) < 1e15:
        return str(int(number))
    return repr(number)


def steering_label(law: str, use_alpha: Any = True) -> str:
    """``basic``, ``comp``, or ``comp-ab`` for a run driven with a and b alone."""
    if law != "compensated":
        return str(law)
    return "comp" + ("" if str(use_alpha).lower() == "true" else "-ab")


def bounded(name: str) -> str:
    """The name itself when it is short and plain; else its readable part (characters a shell
    would trip over, such as the brackets, braces and colons of a list or a route given on the
    command line, made '-') and a hash of all of it, so that two names never meet."""
    safe = _AWKWARD.sub("-", name).strip("-")
    if safe == name and len(name) <= MAX_NAME_CHARS:
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:10]
    return f"{safe[:MAX_NAME_CHARS - 11]}-{digest}"


def run_name(law: str, use_alpha: Any, direction: str, radius_m: Any, speed_m_s: Any,
             extra: str = "") -> str:
    """Folder name of a run: ``basic_right_r30_v0.7``, then any other overrides, with every
    number in full (two runs that differ in any setting never share a folder)."""
    name = (f"{steering_label(law, use_alpha)}_{direction}"
            f"_r{format_number(radius_m)}_v{format_number(speed_m_s)}")
    extra = str(extra or "").replace("/", "-")
    return bounded(f"{name}_{extra}" if extra else name)


def route_run_name(route: str, driver: str, speed_m_s: Any, extra: str = "") -> str:
    """Folder name of a route run: ``lawnmower_tracker_v0.7``, then any other overrides."""
    name = f"{route}_{driver}_v{format_number(speed_m_s)}"
    extra = str(extra or "").replace("/", "-")
    return bounded(f"{name}_{extra}" if extra else name)


def job_dir(stage: str, name: str) -> str:
    """Default output folder (under outputs/) of a job of this stage."""
    return {"simulate": f"runs/{name}", "route": f"routes/{name}"}.get(stage, str(stage))


def _select(root, key: str, default):
    from omegaconf import OmegaConf
    value = OmegaConf.select(root, key, default=default, throw_on_resolution_failure=False)
    return default if value is None and default is not None else value


def run_name_of(_root_) -> str:
    """Resolver ``${frtv_run_name:}``: the run folder name of the config it is resolved in.
    Reads the config's root, so that the hydra node alone (``--cfg hydra --resolve``) still
    resolves, to the defaults' name."""
    if _select(_root_, "stage", "study") == "route":
        return route_run_name(_select(_root_, "route.name", "route"),
                              _select(_root_, "drive.driver", "tracker"),
                              _select(_root_, "drive.speed_m_s", 0.7),
                              _select(_root_, "hydra.job.override_dirname", ""))
    return run_name(_select(_root_, "steering.law", "basic"),
                    _select(_root_, "steering.use_alpha", True),
                    _select(_root_, "run.direction", "right"),
                    _select(_root_, "run.radius_m", 30.0), _select(_root_, "run.speed_m_s", 0.7),
                    _select(_root_, "hydra.job.override_dirname", ""))


def job_dir_of(_root_) -> str:
    """Resolver ``${frtv_job_dir:}``: the default output folder of the config's job."""
    return job_dir(_select(_root_, "stage", "study"), run_name_of(_root_))
