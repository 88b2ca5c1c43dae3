"""Hydra entry point: compose the config, check it, dispatch to a stage."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from frtv_dart.params import ConfigError
from pipeline import config

CONF_DIR = config.CONF_DIR
_HYDRA_OWN = {".hydra"}


def _output_dir() -> Path:
    return Path(HydraConfig.get().runtime.output_dir)


def _discard_hydra_files(out_dir: Path) -> None:
    """Remove what Hydra wrote for a refused job, if that is all the folder holds."""
    if not out_dir.is_dir():
        return
    entries = list(out_dir.iterdir())
    if all(e.name in _HYDRA_OWN or e.suffix == ".log" for e in entries):
        for entry in entries:
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        try:
            out_dir.rmdir()
        except OSError:
            pass


def run_stage(cfg: DictConfig, out_dir: Path):
    """Validate the whole config for the chosen stage, then run it."""
    stage = config.check_stage(cfg)
    if stage == "simulate":
        from pipeline.stages import simulate
        settings = config.run_settings(cfg)
        return simulate.main(settings, out_dir, resume=bool(cfg.resume))
    if stage == "index":
        from pipeline.stages import index
        return index.main(cfg.index.source)
    if stage == "fit":
        from pipeline.stages import fit
        return fit.main(config.to_dataclass(cfg, "fit", config.FitConfig), out_dir)
    if stage == "report":
        from pipeline.stages import report
        return report.main(config.to_dataclass(cfg, "report", config.ReportConfig), out_dir)
    if stage == "study":
        from pipeline.stages import study
        return study.main(cfg, out_dir)
    raise AssertionError(stage)


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig):
    """``python -m pipeline [stage=...] [overrides]``."""
    out_dir = _output_dir()
    try:
        return run_stage(cfg, out_dir)
    except ConfigError as exc:
        _discard_hydra_files(out_dir)
        print(f"error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"warning: {message}\n"


def _launcher(argv: list[str]) -> str:
    """The launcher the command line picks (the last ``hydra/launcher=`` wins), or basic."""
    picked = [a.split("=", 1)[1] for a in argv if a.startswith("hydra/launcher=")]
    return picked[-1] if picked else "basic"


def _will_log_runs(argv: list[str]) -> bool:
    """Whether this command runs turns in this process and logs them (a cheap guess from
    the command line; a wrong guess costs only time: without a helper, logs are written here)."""
    if "stage=simulate" not in argv:
        return False
    if "log=off" in argv or {"log.mcap=false", "log.rerun=false"} <= set(argv):
        return False
    return _launcher(argv) == "basic"


def _multirun(argv: list[str]) -> bool:
    return bool({"-m", "--multirun"} & set(argv))


def _will_fork_pool(argv: list[str]) -> bool:
    """Whether this command is a sweep on the fork-pool launcher (a cheap guess from the
    command line; a wrong guess costs only time: without a warm pool the launcher warms up)."""
    return _multirun(argv) and _launcher(argv) == "forkpool"


def entry() -> None:
    """Console-script entry: check every job first, then hand over to Hydra."""
    import warnings

    from pipeline import forkpool, server
    from pipeline.sinks import writer
    argv = sys.argv[1:]
    if _will_fork_pool(argv):
        forkpool.start_warm_pool()  # it warms up on the other core while we start up
    from pipeline.preflight import preflight
    warnings.formatwarning = _one_line_warning  # a skipped folder is one line, not a code dump
    # A served turn writes its logs itself: it has the sinks imported and nothing to overlap
    # the writing with (a helper measured 10 % slower there, and 7 % faster on a sweep).
    if _will_log_runs(argv) and (_multirun(argv) or not server.serving()):
        writer.start()  # its imports overlap ours and the simulation
    try:
        try:
            preflight(argv)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            sys.exit(2)
        config.register()
        config.register_resolvers()
        try:
            main()
        finally:
            writer.drain()  # every run handed to the log writer is whole before we exit
    finally:
        forkpool.stop_warm_pool()
