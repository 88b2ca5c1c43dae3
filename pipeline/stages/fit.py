"""Fit stage: a and b (Eqs. 7, 12-13) from basic runs or the source's table, and alpha (Eq. 14)
from the alpha passes (``frtv_dart.compensation``).

The runs are given exactly: by the study (the runs each of its steps made or reused) or, on the
command line, as sweep folders whose index lists their runs. Every run is verified against its
summary; runs of another vehicle, speed or direction, and alpha-pass runs that did not drive
with exactly the coefficients fitted before them, are refused by name.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from frtv_dart import compensation as comp
from frtv_dart.compensation import FORMS, Coefficients
from frtv_dart.params import ConfigError
from frtv_dart.record import STATUS_COMPLETED
from pipeline import files
from pipeline.coefficients import COEFFICIENTS_FILE, write_coefficients
from pipeline.config import REFERENCE_TABLES, FitConfig, existing_path, to_dataclass
from pipeline.rundir import LoadedRun, RunFolder, RunFolderError
from pipeline.stages.index import RUNS_PARQUET, run_folders

log = logging.getLogger("frtv")

TABLE_COLUMNS = ("radius_mm", "algorithm", "theta_deg", "x_mm", "y_mm", "error_mm")
# The source's conditions, for a fit from its own tables.
SOURCE_VEHICLE = "frtv"
SOURCE_SPEED_M_S = 0.7


def sweep_runs(folder: Path, key: str, with_trajectory: bool = True) -> list[LoadedRun]:
    """The verified runs of a sweep folder: those its index lists, else every run folder in it
    (raises ConfigError naming ``key`` for a run that does not verify)."""
    index = folder / RUNS_PARQUET
    if index.is_file():
        try:
            listed = pd.read_parquet(index)
            run_dirs = [folder / str(run) for run in listed["run"]]
        except Exception as exc:
            raise ConfigError(f"{key} '{folder}': its index {index} is unreadable ({exc})") from None
    else:
        run_dirs = run_folders(folder)
    loaded = []
    for run_dir in run_dirs:
        try:
            loaded.append(RunFolder(run_dir).load(with_trajectory=with_trajectory))
        except RunFolderError as exc:
            raise ConfigError(f"{key} '{folder}' holds a run that does not verify: {exc}") from None
    if not loaded:
        raise ConfigError(f"{key} must be a sweep folder holding runs, got '{folder}' (none)")
    return loaded


def _completed(runs: list[LoadedRun], key: str) -> list[LoadedRun]:
    bad = [f"{r.folder.name}: {r.record.status} {r.record.reason}".strip()
           for r in runs if r.record.status != STATUS_COMPLETED]
    if bad:
        raise ConfigError(f"{key} holds runs that did not complete, which the fit cannot use: "
                          + "; ".join(bad))
    return runs


def _one(runs: list[LoadedRun], key: str, what: str, value_of) -> object:
    values = sorted({repr(value_of(r.record.config)) for r in runs})
    if len(values) != 1:
        raise ConfigError(f"{key} mixes {what} {', '.join(values)}: fit one at a time")
    return value_of(runs[0].record.config)


def samples_of(runs: list[LoadedRun]) -> pd.DataFrame:
    """The samples of runs with their target radius in mm (for Eq. 7)."""
    frames = []
    for r in runs:
        s = r.record.samples.copy()
        s["radius_mm"] = 1000.0 * float(r.record.config["run"]["radius_m"])
        frames.append(s)
    return pd.concat(frames, ignore_index=True)


def table_samples(path: Path) -> pd.DataFrame:
    """Basic-law rows of a table in the source's layout, checked (raises ConfigError)."""
    try:
        table = pd.read_csv(path)
    except Exception as exc:
        raise ConfigError(f"fit.source must be a readable CSV table, got '{path}' ({exc})") from None
    missing = set(TABLE_COLUMNS) - set(table.columns)
    if missing:
        raise ConfigError(f"fit.source table '{path}' lacks columns {sorted(missing)}")
    table = table[table["algorithm"] == "basic"].copy()
    for column in ("radius_mm", "theta_deg", "x_mm", "y_mm", "error_mm"):
        values = pd.to_numeric(table[column], errors="coerce")
        if values.isna().any() or not np.isfinite(values).all():
            row = int(values.index[values.isna() | ~np.isfinite(values.fillna(0))][0])
            raise ConfigError(f"fit.source table '{path}': column {column} must hold finite "
                              f"numbers, got {table.loc[row, column]!r} in row {row + 2}")
        table[column] = values.astype(float)
    if (table["radius_mm"] <= 0).any():
        raise ConfigError(f"fit.source table '{path}': radius_mm must be > 0")
    # The tables' error column is |rho - R|; the basic law drives outside the circle, and the
    # sign is recomputed from the position (what Eq. 7 fits).
    from frtv_dart.metrics import radial_error
    table["radial_error_mm"] = radial_error(table["x_mm"], table["y_mm"], table["radius_mm"])
    return table


@dataclass
class FitInputs:
    """What one fit reads: the basic samples (and their runs) and the alpha passes' runs."""

    vehicle: str
    speed_m_s: float
    samples: pd.DataFrame
    ground: str = "hard"
    basic_runs: list[LoadedRun] = field(default_factory=list)
    alpha_passes: list[list[LoadedRun]] = field(default_factory=list)
    source: str = ""
    min_radii: int = 2
    refine_b: bool = False


def inputs_from_runs(basic: list[LoadedRun], alpha_passes: list[list[LoadedRun]],
                     min_radii: int = 2, key: str = "fit.source",
                     refine_b: bool = False) -> FitInputs:
    """Check the runs a fit is given and gather its inputs (raises ConfigError)."""
    basic = _completed(basic, key)
    laws = {r.record.config["steering"]["law"] for r in basic}
    if laws != {"basic"}:
        raise ConfigError(f"{key} must hold basic-law runs only, got laws {sorted(laws)}")
    vehicle = _one(basic, key, "vehicles", lambda c: c["vehicle"])
    speed = _one(basic, key, "speeds", lambda c: c["run"]["speed_m_s"])
    direction = _one(basic, key, "directions", lambda c: c["run"]["direction"])
    ground = _one(basic, key, "grounds", lambda c: c["ground"])
    radii = sorted({float(r.record.config["run"]["radius_m"]) for r in basic})
    if len(radii) < min_radii:
        raise ConfigError(f"{key} holds completed basic runs at {len(radii)} radii: the fit "
                          f"needs {min_radii} or more (fit.min_radii)")
    for k, runs in enumerate(alpha_passes):
        pass_key = f"fit.alpha_sources[{k}]"
        _completed(runs, pass_key)
        for r in runs:
            c = r.record.config
            if c["vehicle"] != vehicle or c["run"]["speed_m_s"] != speed or \
                    c["run"]["direction"] != direction or c["ground"] != ground or \
                    c["steering"]["law"] != "compensated":
                raise ConfigError(f"{pass_key}: run {r.folder.name} is not a compensated run of "
                                  "the basic runs' vehicle, speed, direction and ground")
    return FitInputs(vehicle=vehicle["name"], speed_m_s=float(speed), samples=samples_of(basic),
                     ground=str(ground.get("name", "")),
                     basic_runs=basic, alpha_passes=alpha_passes, min_radii=min_radii,
                     refine_b=refine_b,
                     source=", ".join(sorted({str(r.folder.parent) for r in basic})))


def _same(a, b) -> bool:
    return a is not None and b is not None and len(a) == len(b) and all(
        math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-15) for x, y in zip(a, b))


def fit(inputs: FitInputs) -> Coefficients:
    """a, b, then one alpha step per alpha pass (pure: no files)."""
    try:
        compensation = comp.fit_ab(inputs.samples, inputs.min_radii)
    except ValueError as exc:
        raise ConfigError(f"fit.source '{inputs.source}' cannot be fitted: {exc} "
                          "(sample more angles: run.max_theta_deg, run.theta_step_deg)") from None
    thetas = np.asarray(compensation.per_theta["theta_deg"], dtype=float)
    alpha, b = None, compensation.b
    for k, runs in enumerate(inputs.alpha_passes):
        key = f"fit.alpha_sources[{k}]"
        for r in runs:
            steering = r.record.config["steering"]
            driven_alpha = steering.get("alpha") if steering.get("use_alpha") else None
            expected_alpha = alpha.coefficients if alpha is not None else None
            if not (_same(steering.get("a"), compensation.a.coefficients)
                    and _same(steering.get("b"), b.coefficients)
                    and (driven_alpha == expected_alpha if expected_alpha is None
                         else _same(driven_alpha, expected_alpha))):
                raise ConfigError(f"{key}: run {r.folder.name} did not drive with the a, b "
                                  f"{'and alpha ' if expected_alpha else ''}this fit gives "
                                  f"before pass {k + 1} (drive the passes in order)")
        pass_runs = [comp.pass_run_from_trajectory(r.folder.name,
                                                   r.record.config["run"]["radius_m"],
                                                   r.record.config["run"]["direction"],
                                                   r.record.trajectory) for r in runs]
        try:
            step = comp.alpha_step(pass_runs, alpha, thetas,
                                   refine_b=b if inputs.refine_b else None)
        except ValueError as exc:
            raise ConfigError(f"{key}: {exc}") from None
        compensation.alpha_passes.append(step)
        alpha = step.fitted
        b = step.b_fitted or b
    compensation.alpha = alpha
    compensation.b = b
    sources = {"basic_runs": [r.run_id for r in inputs.basic_runs],
               "basic_source": inputs.source,
               "alpha_passes": [[r.run_id for r in runs] for runs in inputs.alpha_passes]}
    return Coefficients(vehicle=inputs.vehicle, speed_m_s=inputs.speed_m_s, ground=inputs.ground,
                        compensation=compensation, sources=sources)


def coefficients_table(coefficients: Coefficients) -> pd.DataFrame:
    """One row per theta: the per-angle a, b data, the fitted curves, alpha."""
    c = coefficients.compensation
    rows = []
    for r in c.per_theta.itertuples():
        theta = float(r.theta_deg)
        rows.append({"theta_deg": theta, "a_data": r.a, "a_fit": float(c.a(theta)),
                     "b_data_mm": r.b, "b_fit_mm": float(c.b(theta)), "r2_eq7": r.r2,
                     "alpha_fit": float(c.alpha(theta)) if c.alpha else np.nan})
    return pd.DataFrame(rows)


def _terms(curve) -> str:
    return " ".join(f"{v:+.6g}" + ("" if t == "1" else f"·{t.replace('theta', 'θ')}")
                    for v, t in zip(curve.coefficients, FORMS[curve.form]))


def coefficients_markdown(coefficients: Coefficients, level: int = 1) -> str:
    """The coefficients as a readable Markdown document (headings from ``level``)."""
    c = coefficients.compensation
    h = "#" * level
    lines = [f"{h} Steering-compensation coefficients", "",
             f"Vehicle `{coefficients.vehicle}`, speed {coefficients.speed_m_s:g} m/s; θ is the "
             "angle swept about the ideal centre (deg), radii and b are in mm. "
             "R_C = (R_target − b(θ)) / (1 + a(θ)) (Eq. 9), R = R_C / α(θ) (Eq. 14).", "",
             f"**Table C1 — the fitted curves at {coefficients.speed_m_s:g} m/s.**", "",
             "| curve | fitted | R² |", "| --- | --- | --- |"]
    for name, curve in (("a(θ)", c.a), ("b(θ)", c.b), ("α(θ)", c.alpha)):
        if curve is None:
            lines.append(f"| {name} | not fitted | |")
        else:
            r2 = f"{curve.r2:.6f}" if math.isfinite(curve.r2) else "—"
            lines.append(f"| {name} | {_terms(curve)} | {r2} |")
    lines += ["", f"**Table C2 — a and b per angle (Eq. 7 over the radii) beside the fitted "
              f"curves, at {coefficients.speed_m_s:g} m/s.**", "",
              "| θ (deg) | a (data) | a (fit) | b data (mm) | b fit (mm) | R² of Eq. 7 | α |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in c.per_theta.itertuples():
        alpha = f"{float(c.alpha(r.theta_deg)):.5f}" if c.alpha else "—"
        lines.append(f"| {r.theta_deg:g} | {r.a:.6f} | {float(c.a(r.theta_deg)):.6f} | "
                     f"{r.b:.1f} | {float(c.b(r.theta_deg)):.1f} | {r.r2:.5f} | {alpha} |")
    if c.alpha_passes:
        lines += ["", f"{h}# Alpha passes", "",
                  f"**Table C3 — the alpha passes at {coefficients.speed_m_s:g} m/s.**", "",
                  "| pass | driven with α | fitted α | predicted largest residual (% of R) |",
                  "| --- | --- | --- | --- |"]
        for k, p in enumerate(c.alpha_passes, start=1):
            driven = _terms(p.driven_with) if p.driven_with else "none (a and b alone)"
            lines.append(f"| {k} | {driven} | {_terms(p.fitted)} | "
                         f"{p.predicted_residual_pct:.3f} |")
    return "\n".join(lines) + "\n"


def write_fit(coefficients: Coefficients, out_dir: Path) -> Path:
    """coefficients.csv, .md, then coefficients.json (last: it marks a complete fit)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    # An earlier fit's json goes first: until the new one lands the folder holds no fit.
    (out_dir / COEFFICIENTS_FILE).unlink(missing_ok=True)
    files.write_csv(out_dir / "coefficients.csv", coefficients_table(coefficients))
    files.write_text(out_dir / "coefficients.md", coefficients_markdown(coefficients))
    write_coefficients(out_dir / COEFFICIENTS_FILE, coefficients)
    return out_dir / COEFFICIENTS_FILE


def headline(coefficients: Coefficients) -> str:
    """One line: the fitted curves at 40 deg."""
    c = coefficients.compensation
    text = f"fit: a(40)={float(c.a(40.0)):.5f} b(40)={float(c.b(40.0)):.0f} mm"
    if c.alpha:
        text += f" alpha(40)={float(c.alpha(40.0)):.4f} after {len(c.alpha_passes)} passes"
    return text


@dataclass
class FitJob:
    inputs: FitInputs

    def run(self, out_dir: Path) -> Coefficients:
        coefficients = fit(self.inputs)
        path = write_fit(coefficients, out_dir)
        log.info(f"{headline(coefficients)} -> {path}")
        return coefficients


def prepare(cfg: DictConfig) -> FitJob:
    """Read and check the fit's sources (raises ConfigError naming the bad one)."""
    fit_cfg = to_dataclass(cfg, "fit", FitConfig)
    from pipeline.outputs import job_output_dir, not_a_study
    not_a_study(job_output_dir(cfg), "hydra.run.dir")
    source = existing_path(fit_cfg.source, "fit.source",
                           "a sweep folder of basic runs or a CSV table in the source's layout "
                           f"(the source's own tables: {REFERENCE_TABLES})")
    if source.is_file():
        if fit_cfg.alpha_sources:
            raise ConfigError("fit.alpha_sources needs basic runs in fit.source, not a table")
        inputs = FitInputs(vehicle=SOURCE_VEHICLE, speed_m_s=SOURCE_SPEED_M_S,
                           samples=table_samples(source), source=str(source),
                           min_radii=fit_cfg.min_radii)
        return FitJob(inputs)
    basic = sweep_runs(source, "fit.source", with_trajectory=False)
    passes = []
    for k, folder in enumerate(fit_cfg.alpha_sources):
        key = f"fit.alpha_sources[{k}]"
        passes.append(sweep_runs(existing_path(folder, key, "an existing sweep folder",
                                               folder=True), key))
    return FitJob(inputs_from_runs(basic, passes, fit_cfg.min_radii, refine_b=fit_cfg.refine_b))
