"""Loading a study directory: its runs, config, targets and fitted coefficients (and the source's
published tables), and the samples of every completed run as one frame with the derived
quantities the tables and figures need."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from frtv_dart.compensation import Coefficients, relative_radius_error, simulated_radius_mm
from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.params import ConfigError
from frtv_dart.record import STATUS_COMPLETED, RunRecord
from pipeline import runs
from pipeline.coefficients_io import COEFFICIENTS_FILE, read_coefficients
from pipeline.config import StudyConfig

REPO = Path(__file__).resolve().parents[3]
PAPER_TABLES = REPO / "data" / "reference" / "paper_tables.csv"
README = REPO / "README.md"
# Sweep folders of one speed, in the order the study makes them.
GROUPS = ("basic", "alpha_pass", "compensated", "heldout")
ANALYSIS_2 = ("compensated", "heldout")  # groups driven with the full compensation
HEADLINE_THETA_DEG = 40.0  # the source's headline angle; a shorter study uses its last angle


@dataclass
class LoadedRun:
    """One run folder that could be read, and the sweep it belongs to."""

    group: str
    folder: str  # relative to the study directory
    record: RunRecord

    @property
    def completed(self) -> bool:
        """Whether the run completed (only completed runs enter tables and fits)."""
        return self.record.status == STATUS_COMPLETED


@dataclass
class Targets:
    """The study's error targets at the headline angle (percent of R_target)."""

    target_error_pct: float
    aim_error_pct: float
    heldout_target_error_pct: float
    from_config: bool


@dataclass
class Study:
    """Everything the report reads from a study directory."""

    source: Path
    runs: list[LoadedRun]
    unreadable: list[str]
    coefficients: dict[float, Coefficients] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    config: dict | None = None
    overrides: list[str] = field(default_factory=list)
    targets: Targets | None = None

    @property
    def left_out(self) -> list[LoadedRun]:
        """The runs read but not completed (failed, time limit or incomplete)."""
        return [r for r in self.runs if not r.completed]


def _no_usable_runs(source, why: str) -> ConfigError:
    """The refusal when report.source holds nothing to report."""
    return ConfigError(f"report.source must be a study directory holding completed runs "
                       f"(STUDY/v<speed>/basic/<run>/summary.json, ...), got '{source}' ({why})")


def _group_dirs(source: Path) -> list[tuple[str, Path]]:
    """(group, folder) of every sweep folder of every speed folder of the study."""
    found = []
    for speed_dir in sorted(p for p in source.glob("v*") if p.is_dir()):
        for group in GROUPS:
            if (speed_dir / group).is_dir():
                found.append((group, speed_dir / group))
    return found


def _load_group(source: Path, group: str, sweep_dir: Path) -> tuple[list[LoadedRun], list[str]]:
    """The readable runs of one sweep folder, and a line for each folder that is not."""
    loaded, unreadable = [], []
    for folder in runs.run_folders(sweep_dir):
        rel = str(folder.relative_to(source))
        try:
            loaded.append(LoadedRun(group, rel, runs.load_run(folder, with_trajectory=False)))
        except runs.RunFolderError as exc:
            unreadable.append(f"{rel}: {exc}")
    return loaded, unreadable


def _read_yaml(path: Path):
    """A YAML file as plain data (None when absent or unreadable)."""
    from omegaconf import OmegaConf
    try:
        node = OmegaConf.load(path)
    except Exception:  # a report must not fail on a damaged Hydra file
        return None
    try:
        return OmegaConf.to_container(node, resolve=True)
    except Exception:
        return OmegaConf.to_container(node, resolve=False)


def _targets(config: dict | None) -> Targets:
    """Targets from the study's own config, else the defaults of its schema."""
    defaults = StudyConfig()
    study = (config or {}).get("study") or {}
    keys = ("target_error_pct", "aim_error_pct", "heldout_target_error_pct")
    values = {k: float(study.get(k, getattr(defaults, k))) for k in keys}
    return Targets(**values, from_config=all(k in study for k in keys))


def _load_coefficients(study: Study, speeds) -> None:
    """coefficients.json of every speed; a missing one is noted, not fatal."""
    for speed in speeds:
        path = study.source / f"v{speed:g}" / "fit" / COEFFICIENTS_FILE
        try:
            study.coefficients[speed] = read_coefficients(path, key="report.source")[0]
        except ConfigError as exc:
            study.notes.append(f"no coefficients for {speed:g} m/s: {exc}")


def load_study(source) -> Study:
    """Read a study directory (raises ConfigError naming report.source when it holds no runs)."""
    if not source:
        raise ConfigError("report.source must be a study directory (the folder stage=study "
                          "wrote), got None")
    source = Path(source)
    if not source.is_dir():
        raise _no_usable_runs(source, "no such directory")
    loaded, unreadable = [], []
    for group, sweep_dir in _group_dirs(source):
        got, bad = _load_group(source, group, sweep_dir)
        loaded += got
        unreadable += bad
    if not any(r.completed for r in loaded):
        raise _no_usable_runs(source, f"{len(loaded)} runs read, none completed")
    config = _read_yaml(source / ".hydra" / "config.yaml")
    study = Study(source=source, runs=loaded, unreadable=unreadable,
                  config=config if isinstance(config, dict) else None,
                  overrides=_read_yaml(source / ".hydra" / "overrides.yaml") or [])
    study.targets = _targets(study.config)
    _load_coefficients(study, sorted({_speed(r.record) for r in loaded}))
    return study


def read_paper_tables() -> pd.DataFrame | None:
    """The source's published Tables 2.1-4.2 (None if the reference file is missing)."""
    return pd.read_csv(PAPER_TABLES) if PAPER_TABLES.is_file() else None


# --------------------------------------------------------------------------------------------
# The samples of every usable run, with the derived quantities the figures need


def _speed(record: RunRecord) -> float:
    """The run's forward speed (m/s)."""
    return float(record.config["run"]["speed_m_s"])


def algorithm_label(steering: dict) -> str:
    """``basic``, ``compensated-<method>``, or ``compensated-<method>-ab`` (a, b alone)."""
    if steering.get("law") != "compensated":
        return "basic"
    return f"compensated-{steering.get('method')}" + ("" if steering.get("use_alpha") else "-ab")


def table_id(group: str, algorithm: str, radius_m: float, speed_m_s: float) -> str:
    """Name of one table (and its files), e.g. ``compensated-radius_r30_v0.7``; held-out runs
    are prefixed ``heldout_`` (the algorithm alone tells the other sweeps apart)."""
    prefix = "heldout_" if group == "heldout" else ""
    return f"{prefix}{algorithm}_r{radius_m:g}_v{speed_m_s:g}"


def _run_samples(run: LoadedRun) -> pd.DataFrame:
    """One run's samples in the source's layout plus radius, position and Eq. 18 columns."""
    config, steering = run.record.config, run.record.config["steering"]
    radius_m, speed = float(config["run"]["radius_m"]), _speed(run.record)
    s = run.record.samples[SAMPLE_COLUMNS].copy()
    algorithm = algorithm_label(steering)
    s.insert(0, "table", table_id(run.group, algorithm, radius_m, speed))
    s.insert(1, "radius_mm", 1000.0 * radius_m)
    s.insert(2, "algorithm", algorithm)
    s["speed_m_s"], s["group"], s["run"] = speed, run.group, run.folder
    s["radius_m"], s["method"] = radius_m, steering.get("method") or ""
    # Left turns mirror x; every derived quantity is in the right-turn frame.
    x_right_mm = s["x_mm"].abs() if config["run"].get("direction") == "left" else s["x_mm"]
    theta = np.radians(s["theta_deg"])
    s["r_sim_mm"] = simulated_radius_mm(x_right_mm, s["y_mm"], s["theta_deg"])
    s["radius_error_mm"] = s["r_sim_mm"] - s["radius_mm"]
    s["rel_radius_error_pct"] = 100.0 * relative_radius_error(s["radius_mm"], s["r_sim_mm"])
    s["dx_mm"] = x_right_mm - s["radius_mm"] * (1.0 - np.cos(theta))
    s["dy_mm"] = s["y_mm"] - s["radius_mm"] * np.sin(theta)
    return s


def samples_frame(study: Study) -> pd.DataFrame:
    """Samples of every completed run (failed and incomplete runs are left out)."""
    return pd.concat([_run_samples(r) for r in study.runs if r.completed], ignore_index=True)


def headline_theta_deg(samples: pd.DataFrame) -> float:
    """40 deg when every run reached it, else the largest angle every run reached."""
    common = None
    for _, s in samples.groupby("run"):
        angles = set(s["theta_deg"][s["theta_deg"] > 0])
        common = angles if common is None else common & angles
    if not common:
        return float(samples["theta_deg"].max())
    return HEADLINE_THETA_DEG if HEADLINE_THETA_DEG in common else float(max(common))
