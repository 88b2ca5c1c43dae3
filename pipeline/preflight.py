"""Checks every job of a command before Hydra starts: one clear line for a bad setting.

The command line is composed here exactly as Hydra will compose it, once per job of a sweep,
and each job's settings are converted to their dataclasses (which check ranges and
relations). Hydra's own composition errors (an unknown group option, key or type) are turned
into one line that names the setting. Nothing is written before all of this has passed.
"""

from __future__ import annotations

import itertools
import os
import re
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser

from frtv_dart.params import ConfigError
from pipeline import config
from pipeline.sweep_configs import derive_sweep_config

_MULTIRUN_FLAGS = ("-m", "--multirun")
# Commands whose every job has been checked in this process (see pipeline.sweeper).
checked_commands: list[tuple[str, ...]] = []


def _one_line(exc: Exception, override_hint: str = "") -> str:
    """A Hydra/OmegaConf error as one line naming the setting."""
    text = str(exc)
    if exc.__cause__ is not None:
        text += "\n" + str(exc.__cause__)
    lines = [ln.strip() for ln in text.splitlines()]
    missing = re.search(r"Could not find '([^']+)/([^']+)'", text)
    if missing:
        group, option = missing.groups()
        options = []
        if "Available options" in text:
            after = text.split("Available options", 1)[1].splitlines()[1:]
            options = []
            for ln in after:
                if not ln.startswith("\t"):
                    break
                options.append(ln.strip())
        allowed = ", ".join(options) if options else "an existing option"
        return f"{group} must be one of {allowed}, got '{option}'"
    key = re.search(r"full_key: (\S+)", text)
    conversion = re.search(r"Value '([^']*)' of type '\w+' could not be converted to (\w+)", text)
    if key and conversion:
        value, kind = conversion.groups()
        return f"{key.group(1)} must be a {kind.lower()}, got '{value}'"
    unknown = re.search(r"Key '([^']+)' not in '(\w+)'", text)
    if key and unknown:
        return f"{key.group(1)} is not a setting ({unknown.group(2)} has no key '{unknown.group(1)}')"
    first = next((ln for ln in lines if ln), type(exc).__name__)
    return f"{override_hint}{first}" if override_hint else first


def _jobs(task: list[str], multirun: bool) -> list[list[str]]:
    """The override list of every job the command will run."""
    parser = OverridesParser.create()
    try:
        parsed = parser.parse_overrides(task)
    except Exception as exc:  # the grammar's own error, one line
        raise ConfigError(f"cannot read the overrides {task}: {_one_line(exc)}") from None
    choices = []
    for override in parsed:
        if override.is_sweep_override():
            if not multirun:
                raise ConfigError(f"{override.input_line} sweeps several values: add -m "
                                  "(--multirun) to run one job per value")
            key = override.get_key_element()
            choices.append([f"{key}={v}" for v in override.sweep_string_iterator()])
        else:
            choices.append([override.input_line])
    return [list(combo) for combo in itertools.product(*choices)] or [[]]


def _writable_dir(path: Path, key: str) -> None:
    """The output folder can be created and written (checked on its nearest existing ancestor)."""
    probe = path.resolve()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key} must be a folder this user can write, got '{path}' "
                          f"('{probe}' is {'not a folder' if not probe.is_dir() else 'not writable'})")


def _output_dir(hydra_overrides: list[str], multirun: bool) -> tuple[Path, str]:
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    for override in hydra_overrides:
        if override.startswith(f"{key}="):
            return Path(override.split("=", 1)[1]), key
    return Path("outputs"), key


def check_job(cfg) -> None:
    """Everything a job of this config needs, short of running it (raises ConfigError)."""
    stage = config.check_stage(cfg)
    if stage in ("simulate", "study"):
        settings = config.run_settings(cfg)
        if stage == "simulate":
            from pipeline.stages.simulate import Prepared
            Prepared(settings)
        else:
            config.to_dataclass(cfg, "study", config.StudyConfig)
    elif stage == "fit":
        fit = config.to_dataclass(cfg, "fit", config.FitConfig)
        if not fit.source or not Path(fit.source).exists():
            raise ConfigError(f"fit.source must be an existing sweep directory or CSV table, "
                              f"got {fit.source!r}")
        if fit.alpha_source and not Path(fit.alpha_source).is_dir():
            raise ConfigError(f"fit.alpha_source must be an existing sweep directory, got "
                              f"{fit.alpha_source!r}")
    elif stage in ("report", "index"):
        source = cfg[stage].source
        if not source or not Path(source).is_dir():
            raise ConfigError(f"{stage}.source must be an existing directory, got {source!r}")


def preflight(argv: list[str]) -> None:
    """Refuse the command with one ConfigError if any of its jobs would be refused."""
    flags = [a for a in argv if a.startswith("-")]
    if any(f not in _MULTIRUN_FLAGS for f in flags):
        return  # --help, --cfg, --info ...: Hydra's own business
    multirun = bool(flags)
    overrides = [a for a in argv if not a.startswith("-")]
    hydra_overrides = [o for o in overrides if o.lstrip("+~").startswith(("hydra.", "hydra/"))]
    task = [o for o in overrides if o not in hydra_overrides]
    jobs = _jobs(task, multirun)
    config.register()
    config.register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(Path(config.CONF_DIR)), version_base="1.3"):
        try:  # the first job with Hydra's own settings (launcher, dirs) checked too
            first = compose(config_name="config", overrides=jobs[0] + hydra_overrides,
                            return_hydra_config=True)
        except Exception as exc:
            raise ConfigError(_one_line(exc)) from None
        check_job(first)
        for job in jobs[1:]:
            try:
                # Composing every job again would cost ~0.1 s each: derived from the first
                # when only plain values differ, as the sweeper's loader will do too.
                cfg = derive_sweep_config(first, jobs[0], job)
                if cfg is None:  # a swept config group: compose it as Hydra will
                    cfg = compose(config_name="config", overrides=job)
            except Exception as exc:
                raise ConfigError(_one_line(exc)) from None
            check_job(cfg)
    GlobalHydra.instance().clear()
    directory, key = _output_dir(hydra_overrides, multirun)
    _writable_dir(directory, key)
    checked_commands.append(tuple(argv))
