"""Study stage: the source's whole study in one command, each step a resumable sub-job.

Per speed: basic sweep -> fit of a, b -> alpha pass (a, b compensation alone) -> fit of alpha
-> compensated sweep (-> held-out sweep) ; then one report over everything. Sweeps run as Hydra
multiruns (new processes) with the launcher this job was given, and reuse their complete runs;
the fits and the report are quick and run in this process.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from frtv_dart.params import ConfigError
from pipeline import config as app_config
from pipeline.coefficients_io import COEFFICIENTS_FILE

# Settings the study decides for its sub-jobs; every other override the user gave is passed on.
_OWN_KEYS = ("stage", "study", "steering", "run.radius_m", "run.speed_m_s", "fit.", "report.",
             "index.", "hydra.")


def speed_dir(study_dir: Path, speed_m_s: float) -> Path:
    """Folder of one speed's part of the study."""
    return study_dir / f"v{speed_m_s:g}"


def _passed_on() -> list[str]:
    hc = HydraConfig.get()
    task = [o for o in hc.overrides.task if not o.lstrip("+~").startswith(_OWN_KEYS)]
    launcher = [o for o in hc.overrides.hydra
                if o.startswith(("hydra/launcher=", "hydra.launcher."))]
    return task + launcher


def _numbers(values) -> str:
    return ",".join(f"{float(v):g}" for v in values)


class _Runner:
    def __init__(self, passed_on: list[str]) -> None:
        self.passed_on = passed_on
        self.failed: list[str] = []

    def call(self, *args: str) -> None:
        command = [sys.executable, "-m", "pipeline", *args]
        result = subprocess.run(command)
        if result.returncode != 0:
            raise StudyStepFailed(f"step failed (exit {result.returncode}): {' '.join(args)}")

    def sweep(self, sweep_dir: Path, radii, speed: float, *steering: str) -> None:
        print(f"study: sweep {sweep_dir}", flush=True)
        self.call("-m", "stage=simulate", *steering, f"run.radius_m={_numbers(radii)}",
                  f"run.speed_m_s={speed:g}", f"hydra.sweep.dir={sweep_dir}", *self.passed_on)
        index = pd.read_parquet(sweep_dir / "runs.parquet")
        for row in index[index["status"] != "completed"].itertuples():
            self.failed.append(f"{sweep_dir.name}/{row.run}: {row.status} {row.reason}".strip())

    def fit(self, out_dir: Path, source: Path, alpha_source: Path | None = None) -> Path:
        """The fit stage, in this process: it takes a second, a new process would take two."""
        from pipeline.stages import fit
        print(f"study: fit {out_dir}", flush=True)
        fit.main(app_config.FitConfig(source=str(source),
                                      alpha_source=str(alpha_source) if alpha_source else None),
                 out_dir)
        return out_dir / COEFFICIENTS_FILE


def _list_failed(failed: list[str]) -> None:
    if failed:
        print("study: these runs did not complete:", file=sys.stderr)
        for item in failed:
            print(f"  {item}", file=sys.stderr)


class StudyStepFailed(RuntimeError):
    """A sub-job of the study exited non-zero."""


def main(cfg: DictConfig, out_dir: Path) -> int:
    """Run the study into ``out_dir``; exits non-zero naming any run that did not complete."""
    study = app_config.to_dataclass(cfg, "study", app_config.StudyConfig)
    runner = _Runner(_passed_on())
    methods = ",".join(study.methods)
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        for speed in study.speeds_m_s:
            base = speed_dir(out_dir, speed)
            runner.sweep(base / "basic", study.radii_m, speed, "steering=basic")
            ab = runner.fit(base / "fit_ab", base / "basic")
            runner.sweep(base / "alpha_pass", study.radii_m, speed, "steering=compensated",
                         f"steering.coefficients={ab}", "steering.use_alpha=false",
                         f"steering.method={methods}")
            full = runner.fit(base / "fit", base / "basic", base / "alpha_pass")
            runner.sweep(base / "compensated", study.radii_m, speed, "steering=compensated",
                         f"steering.coefficients={full}", f"steering.method={methods}")
            if study.heldout_radii_m:
                runner.sweep(base / "heldout", study.heldout_radii_m, speed,
                             "steering=compensated", f"steering.coefficients={full}",
                             f"steering.method={methods}")
        from pipeline.stages import report
        report.main(app_config.ReportConfig(source=str(out_dir)), out_dir / "report")
    except StudyStepFailed as exc:
        _list_failed(runner.failed)
        raise ConfigError(f"study: {exc}") from None
    except ConfigError:
        _list_failed(runner.failed)  # e.g. a fit left with too few runs: say which failed
        raise
    if runner.failed:
        _list_failed(runner.failed)
        sys.exit(1)
    print(f"study: done -> {out_dir} (report: {out_dir / 'report' / 'report.html'})", flush=True)
    return 0
