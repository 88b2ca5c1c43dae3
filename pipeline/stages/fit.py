"""Fit stage: a and b (Eqs. 7, 12-13) from basic runs or the source's table, and alpha
(Eq. 14) from runs driven with the a, b compensation alone."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from frtv_dart import compensation
from frtv_dart.compensation import FORMS, Coefficients
from frtv_dart.params import ConfigError
from frtv_dart.record import STATUS_COMPLETED
from pipeline import runs
from pipeline.coefficients_io import COEFFICIENTS_FILE, write_coefficients
from pipeline.files import atomic_path, write_csv

TABLE_COLUMNS = {"radius_mm", "algorithm", "theta_deg", "x_mm", "y_mm", "error_mm"}
# The source's conditions, for a fit from its own tables.
SOURCE_VEHICLE = "frtv"
SOURCE_SPEED_M_S = 0.7


def samples_of_runs(records, key: str, law_ok) -> tuple[pd.DataFrame, list[dict], list[str]]:
    """Samples of the completed runs ``law_ok`` accepts, with their radius; and what was left out."""
    frames, used, left_out = [], [], []
    for record in records:
        run, steering = record.config["run"], record.config["steering"]
        label = f"{steering['law']} R={run['radius_m']:g} m"
        if record.status != STATUS_COMPLETED:
            left_out.append(f"{label}: {record.status} {record.reason}".strip())
            continue
        if not law_ok(steering):
            continue
        s = record.samples.copy()
        s["radius_mm"] = 1000.0 * run["radius_m"]
        s["speed_m_s"] = run["speed_m_s"]
        s["vehicle"] = record.config["vehicle"]["name"]
        s["config_hash"] = runs.config_hash(record.config)
        s["steering"] = [steering] * len(s)
        frames.append(s)
        used.append({"radius_m": run["radius_m"], "speed_m_s": run["speed_m_s"],
                     "config_hash": runs.config_hash(record.config)})
    data = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return data, used, left_out


def basic_samples(source: Path) -> tuple[pd.DataFrame, dict]:
    """Basic-law samples from a sweep directory or a CSV in the source's table layout."""
    if source.is_file():
        try:
            table = pd.read_csv(source)
        except Exception as exc:
            raise ConfigError(f"fit.source must be a readable CSV table, got '{source}' ({exc})") from None
        missing = TABLE_COLUMNS - set(table.columns)
        if missing:
            raise ConfigError(f"fit.source table '{source}' lacks columns {sorted(missing)}")
        table = table[table["algorithm"] == "basic"].copy()
        table["speed_m_s"] = SOURCE_SPEED_M_S
        table["vehicle"] = SOURCE_VEHICLE
        meta = {"kind": "table", "path": str(source), "vehicle": SOURCE_VEHICLE,
                "speed_m_s": SOURCE_SPEED_M_S, "runs": [], "left_out": []}
        return table, meta
    if not source.is_dir():
        raise ConfigError(f"fit.source must be an existing sweep directory or CSV table, got '{source}'")
    records, problems = runs.load_runs(source)
    data, used, left_out = samples_of_runs(records, "fit.source",
                                           lambda steering: steering["law"] == "basic")
    meta = {"kind": "runs", "path": str(source), "runs": used,
            "left_out": left_out + [f"unreadable: {p}" for p in problems]}
    if len(data):
        for column in ("vehicle", "speed_m_s"):
            values = sorted(data[column].unique())
            if len(values) != 1:
                raise ConfigError(f"fit.source '{source}' mixes {column} {values}: fit one at a time")
        meta["vehicle"] = data["vehicle"].iloc[0]
        meta["speed_m_s"] = float(data["speed_m_s"].iloc[0])
    return data, meta


def fit_ab(samples: pd.DataFrame, methods, min_radii: int, source: str) -> dict:
    """a(theta), b(theta) of each method; refuses a source with too few radii."""
    radii = sorted(samples["radius_mm"].unique()) if len(samples) else []
    if len(radii) < min_radii:
        raise ConfigError(f"fit.source '{source}' holds no usable runs: needs completed basic "
                          f"runs at {min_radii} or more radii, found {len(radii)}")
    fits = {}
    for method in methods:
        try:
            fits[method] = compensation.fit_method(samples, method)
        except ValueError as exc:
            raise ConfigError(f"fit.source '{source}' cannot be fitted by method {method}: "
                              f"{exc} (sample more angles: run.max_heading_deg)") from None
    return fits


def attach_alpha(fits: dict, alpha_source: Path) -> dict:
    """Fit alpha for each method from the alpha-pass runs that drove with its a, b."""
    if not alpha_source.is_dir():
        raise ConfigError(f"fit.alpha_source must be an existing sweep directory, got '{alpha_source}'")
    records, problems = runs.load_runs(alpha_source)
    info = {"path": str(alpha_source), "left_out": [f"unreadable: {p}" for p in problems]}
    for method, fit in fits.items():
        def drove_with_this_fit(steering, method=method, fit=fit):
            return (steering["law"] == "compensated" and steering.get("method") == method
                    and steering.get("use_alpha") is False
                    and np.allclose(steering.get("a") or [np.nan], fit.a.coefficients, rtol=1e-9)
                    and np.allclose(steering.get("b") or [np.nan], fit.b.coefficients, rtol=1e-9))
        data, used, left_out = samples_of_runs(records, "fit.alpha_source", drove_with_this_fit)
        info[method] = {"runs": used}
        info["left_out"] += left_out
        if len(data) == 0 or data["radius_mm"].nunique() < 1:
            warnings.warn(f"fit.alpha_source '{alpha_source}' has no completed a, b-only runs of "
                          f"method {method} with these a, b: alpha not fitted", stacklevel=2)
            continue
        fit.alpha = compensation.fit_alpha(data)
        info[method]["alpha_data"] = compensation.alpha_data(data).to_dict(orient="records")
    info["left_out"] = sorted(set(info["left_out"]))
    return info


def coefficients_table(coefficients: Coefficients) -> pd.DataFrame:
    """One row per method and theta: the per-angle a, b data, the fitted curves, alpha."""
    rows = []
    for method, fit in coefficients.methods.items():
        for r in fit.per_theta.itertuples():
            theta = float(r.theta_deg)
            rows.append({"method": method, "theta_deg": theta, "a_data": r.a, "a_fit": float(fit.a(theta)),
                         "b_data_mm": r.b, "b_fit_mm": float(fit.b(theta)), "r2_eq7": r.r2,
                         "alpha_fit": float(fit.alpha(theta)) if fit.alpha else np.nan})
    return pd.DataFrame(rows)


def _term(coefficients, terms) -> str:
    parts = []
    for c, t in zip(coefficients, terms):
        parts.append(f"{c:+.6g}" + ("" if t == "1" else f"·{t.replace('theta', 'θ')}"))
    return " ".join(parts)


def coefficients_markdown(coefficients: Coefficients) -> str:
    """The coefficients as a readable Markdown document."""
    lines = ["# Steering-compensation coefficients", "",
             f"Vehicle `{coefficients.vehicle}`, speed {coefficients.speed_m_s:g} m/s; θ in degrees, "
             "radii and b in mm.", "",
             "R_C = (R_target − b(θ)) / (1 + a(θ)) (Eq. 9), R = R_C / α(θ) (Eq. 14).", ""]
    for method, fit in coefficients.methods.items():
        lines += [f"## Method `{method}`", "",
                  "| curve | form | R² |", "| --- | --- | --- |"]
        for name, curve in (("a(θ)", fit.a), ("b(θ)", fit.b), ("α(θ)", fit.alpha)):
            if curve is None:
                lines.append(f"| {name} | not fitted | |")
                continue
            lines.append(f"| {name} | {_term(curve.coefficients, FORMS[curve.form])} | {curve.r2:.6f} |")
        lines += ["", "| θ (deg) | a (data) | a (fit) | b data (mm) | b fit (mm) | R² of Eq. 7 | α (fit) |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in fit.per_theta.itertuples():
            alpha = f"{float(fit.alpha(r.theta_deg)):.5f}" if fit.alpha else "—"
            lines.append(f"| {r.theta_deg:g} | {r.a:.6f} | {float(fit.a(r.theta_deg)):.6f} | "
                         f"{r.b:.1f} | {float(fit.b(r.theta_deg)):.1f} | {r.r2:.5f} | {alpha} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def fit(source: Path, alpha_source: Path | None, methods, min_radii: int) -> Coefficients:
    """The whole fit, pure of output files."""
    samples, meta = basic_samples(source)
    fits = fit_ab(samples, methods, min_radii, str(source))
    sources = {"ab": meta}
    if alpha_source is not None:
        sources["alpha"] = attach_alpha(fits, alpha_source)
    return Coefficients(vehicle=meta.get("vehicle", SOURCE_VEHICLE),
                        speed_m_s=float(meta.get("speed_m_s", SOURCE_SPEED_M_S)),
                        methods=fits, sources=sources)


def main(fit_cfg, out_dir: Path, methods=compensation.METHODS) -> Coefficients:
    """Run the stage: fit, then write coefficients.json, .md and .csv into the job folder."""
    if not fit_cfg.source:
        raise ConfigError("fit.source must be a sweep directory of basic runs or a CSV table in "
                          "the source's layout, got None")
    source = Path(fit_cfg.source)
    alpha_source = Path(fit_cfg.alpha_source) if fit_cfg.alpha_source else None
    coefficients = fit(source, alpha_source, methods, fit_cfg.min_radii)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_csv(out_dir / "coefficients.csv", coefficients_table(coefficients))
    with atomic_path(out_dir / "coefficients.md") as tmp:
        tmp.write_text(coefficients_markdown(coefficients))
    write_coefficients(out_dir / COEFFICIENTS_FILE, coefficients)
    left_out = coefficients.sources["ab"].get("left_out", []) + coefficients.sources.get(
        "alpha", {}).get("left_out", [])
    for item in left_out:
        print(f"fit: left out {item}", flush=True)
    parts = []
    for method, f in coefficients.methods.items():
        parts.append(f"{method}: a(40)={float(f.a(40.0)):.5f} b(40)={float(f.b(40.0)):.0f} mm"
                     + (f" alpha(40)={float(f.alpha(40.0)):.4f}" if f.alpha else ""))
    print(f"fit: {'; '.join(parts)} -> {out_dir / COEFFICIENTS_FILE}", flush=True)
    return coefficients
