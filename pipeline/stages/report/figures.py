"""Figures (matplotlib's object API with the Agg canvas: no global backend, no display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from frtv_dart.compensation import FORMS, Coefficients
from pipeline.files import atomic_path

from .data import ANALYSIS_2, Study
from .tables import alpha_table

THEORY_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.2}
ANALYSIS_STYLE = {"basic": {"color": "tab:red", "marker": "o"},
                  "compensated-source": {"color": "tab:orange", "marker": "s"},
                  "compensated-radius": {"color": "tab:blue", "marker": "^"}}
ANALYSIS_LABEL = {"basic": "Analysis 1 (basic)",
                  "compensated-source": "Analysis 2 (compensated, method source)",
                  "compensated-radius": "Analysis 2 (compensated, method radius)"}
_PLOTTED_GROUPS = ("basic",) + ANALYSIS_2  # Analysis 1 and Analysis 2 runs


def _figure(n_panels: int, panel_size=(5.0, 3.8), ncols: int | None = None):
    """A Figure with a grid of axes (returned flat, spare panels hidden)."""
    from matplotlib.figure import Figure
    ncols = ncols or (1 if n_panels == 1 else 2 if n_panels <= 4 else 3)
    nrows = int(np.ceil(n_panels / ncols))
    fig = Figure(figsize=(panel_size[0] * ncols, panel_size[1] * nrows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _save(fig, path: Path) -> Path:
    """Write a figure as PNG atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path


def _theta_colours(thetas):
    """One colour per angle along viridis, so neighbouring angles look alike."""
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    return {t: cmap(i / max(1, len(thetas) - 1)) for i, t in enumerate(thetas)}


def _theta_grid(max_deg, n: int = 100) -> np.ndarray:
    """A dense θ grid (deg) from 0 to ``max_deg``, for smooth curves."""
    return np.linspace(0.0, float(max_deg), n)


def _formula(curve) -> str:
    """A fitted curve as text, e.g. ``+0.00355·θ -1.46e-06·θ²``."""
    terms = FORMS[curve.form]
    return " ".join(f"{c:+.3g}" + ("" if t == "1" else "·" + t.replace("theta", "θ")
                                   .replace("^2", "²"))
                    for c, t in zip(curve.coefficients, terms))


def _draw_eq7_line(ax, coefficients, method, theta, radii_m, colour) -> None:
    """The per-angle straight line ε = a R + b of Eq. 7, from the fitted per-θ a and b."""
    if coefficients is None or method not in coefficients.methods:
        return
    per = coefficients.methods[method].per_theta
    hit = per[per["theta_deg"] == theta] if len(per) else per
    if len(hit) == 0:
        return
    r_mm = 1000.0 * np.array([radii_m.min(), radii_m.max()])
    ax.plot(r_mm / 1000.0, hit["a"].iloc[0] * r_mm + hit["b"].iloc[0], "-", color=colour, lw=1)


def fig06_radius_error(samples: pd.DataFrame, coefficients: Coefficients | None, path: Path):
    """Fig. 6: ε vs target radius, one line per θ, both ε definitions (basic runs)."""
    basic = samples[(samples["group"] == "basic") & (samples["theta_deg"] > 0)]
    thetas = sorted(basic["theta_deg"].unique())
    colours = _theta_colours(thetas)
    fig, axes = _figure(2)
    panels = (("source", "error_mm", "ε = position error (mm)"),
              ("radius", "radius_error_mm", "ε = R_sim − R (mm)"))
    for ax, (method, column, ylabel) in zip(axes, panels):
        for theta in thetas:
            g = basic[basic["theta_deg"] == theta].sort_values("radius_m")
            ax.plot(g["radius_m"], g[column], "o", color=colours[theta], label=f"θ = {theta:g}°")
            _draw_eq7_line(ax, coefficients, method, theta, g["radius_m"], colours[theta])
        ax.set(xlabel="target radius R (m)", ylabel=ylabel,
               title=f"method {method}: data (dots), ε = a·R + b per θ (lines)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    return _save(fig, path)


def fig07_error_vs_angle(samples: pd.DataFrame, path: Path):
    """Fig. 7: the study's error (%) vs rotated angle, one line per radius, per algorithm."""
    data = samples[samples["group"].isin(_PLOTTED_GROUPS)]
    algorithms = [a for a in ANALYSIS_STYLE if a in set(data["algorithm"])]
    fig, axes = _figure(len(algorithms), ncols=len(algorithms))
    for ax, algorithm in zip(axes, algorithms):
        for radius, g in data[data["algorithm"] == algorithm].groupby("radius_m"):
            ax.plot(g["theta_deg"], g["error_pct"], marker="o", ms=3, label=f"R = {radius:g} m")
        ax.set(xlabel="rotated angle θ (deg)", ylabel="error (% of R)", title=algorithm)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def fig08_ab(coefficients: Coefficients, path: Path):
    """Fig. 8: a(θ) and b(θ), per-angle data vs the fitted quadratics, for each method."""
    methods = list(coefficients.methods)
    fig, axes = _figure(2 * len(methods))
    for i, method in enumerate(methods):
        fit = coefficients.methods[method]
        theta = _theta_grid(fit.per_theta["theta_deg"].max())
        for ax, name, curve, unit in ((axes[2 * i], "a", fit.a, "(mm/mm)"),
                                      (axes[2 * i + 1], "b", fit.b, "(mm)")):
            ax.plot(fit.per_theta["theta_deg"], fit.per_theta[name], "o", label="data (Eq. 7)")
            ax.plot(theta, curve(theta), "-", label=f"fit: {_formula(curve)}")
            ax.set(xlabel="rotated angle θ (deg)", ylabel=f"{name} {unit}",
                   title=f"method {method}: {name}(θ), R² = {curve.r2:.4f}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    return _save(fig, path)


def fig09_alpha(coefficients: Coefficients, alpha: pd.DataFrame, path: Path):
    """Fig. 9: α(θ) data (mean ± std over radii) vs the fitted quadratic, for each method."""
    methods = [m for m in coefficients.methods if coefficients.methods[m].alpha is not None]
    fig, axes = _figure(max(1, len(methods)))
    for ax, method in zip(axes, methods):
        curve = coefficients.methods[method].alpha
        data = alpha[alpha["method"] == method]
        ax.errorbar(data["θ (deg)"], data["α data"], yerr=data["α std over radii"], fmt="o",
                    capsize=3, label="data: mean of R_sim/R_target over radii (± std)")
        theta = _theta_grid(data["θ (deg)"].max())
        ax.plot(theta, curve(theta), "-", label=f"fit: {_formula(curve)}")
        ax.set(xlabel="rotated angle θ (deg)", ylabel="α (1)",
               title=f"method {method}: α(θ), R² = {curve.r2:.4f}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def fig_per_radius(samples: pd.DataFrame, column: str, ylabel: str, theory, title: str,
                   path: Path, scale: float = 1.0):
    """Figs. 11-14: one panel per radius, Theory vs Analysis 1 (basic) vs Analysis 2
    (``scale`` converts the column to the plotted unit)."""
    data = samples[samples["group"].isin(_PLOTTED_GROUPS) & (samples["theta_deg"] > 0)]
    radii = sorted(data["radius_m"].unique())
    fig, axes = _figure(len(radii))
    for ax, radius in zip(axes, radii):
        at = data[data["radius_m"] == radius]
        if theory is not None:
            theta = _theta_grid(at["theta_deg"].max(), 50)
            ax.plot(theta, np.full_like(theta, theory(radius)), label="Theory", **THEORY_STYLE)
        for algorithm, style in ANALYSIS_STYLE.items():
            g = at[at["algorithm"] == algorithm].sort_values("theta_deg")
            if len(g):
                ax.plot(g["theta_deg"], scale * g[column], ms=4, label=ANALYSIS_LABEL[algorithm],
                        **style)
        held = " (held out)" if (at["group"] == "heldout").any() else ""
        ax.set(xlabel="rotated angle θ (deg)", ylabel=ylabel, title=f"R = {radius:g} m{held}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def _curve_value(coefficients: Coefficients, method: str, name: str, theta_deg: float) -> float:
    """a, b or alpha of one method at one angle (NaN if not fitted)."""
    fit = coefficients.methods.get(method)
    curve = getattr(fit, name, None) if fit is not None else None
    return float(curve(theta_deg)) if curve is not None else np.nan


def fig_speeds(coefficients: dict[float, Coefficients], theta_deg: float, path: Path):
    """a(θ), b(θ) and α(θ) at the headline angle vs driving speed, per method."""
    fig, axes = _figure(3, ncols=3)
    speeds = sorted(coefficients)
    methods = sorted({m for c in coefficients.values() for m in c.methods})
    for ax, name, unit in zip(axes, ("a", "b", "alpha"), ("(mm/mm)", "(mm)", "(1)")):
        for method in methods:
            values = [_curve_value(coefficients[v], method, name, theta_deg) for v in speeds]
            ax.plot(speeds, values, marker="o", label=f"method {method}")
        ax.set(xlabel="forward speed V_n (m/s)", ylabel=f"{name.replace('alpha', 'α')} {unit}",
               title=f"{name.replace('alpha', 'α')}({theta_deg:g}°) vs speed")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


# Figs. 11-14: (file stem, column, y label, theory curve, scale to the plotted unit, title).
_PER_RADIUS = (
    ("fig11_turning_radius", "r_sim_mm", "turning radius R_sim (m)", lambda r: r, 1e-3,
     "Fig. 11: turning radius vs rotated angle"),
    ("fig12_dx", "dx_mm", "Δx = x_sim − R(1 − cos θ) (mm)", lambda r: 0.0, 1.0,
     "Fig. 12: Δx vs rotated angle"),
    ("fig13_dy", "dy_mm", "Δy = y_sim − R sin θ (mm)", lambda r: 0.0, 1.0,
     "Fig. 13: Δy vs rotated angle"),
    ("fig14_relative_radius_error", "rel_radius_error_pct",
     "(R_theory − R_sim) / R_sim (%)", lambda r: 0.0, 1.0,
     "Fig. 14: relative turning-radius error (Eq. 18)"),
)


def _speed_figures(s: pd.DataFrame, coefficients, speed: float, figures_dir: Path):
    """The figures of one speed's runs."""
    v, out = f"v{speed:g}", []
    tag = f"({speed:g} m/s)"
    if (s["group"] == "basic").any():
        out.append((f"Fig. 6 {tag}: radius error ε vs target radius at each θ, basic runs; left "
                    "the source's ε (position error), right ε = R_sim − R_target.",
                    fig06_radius_error(s, coefficients,
                                       figures_dir / f"fig06_radius_error_{v}.png")))
    out.append((f"Fig. 7 {tag}: the study's error (% of R) vs rotated angle, one line per radius.",
                fig07_error_vs_angle(s, figures_dir / f"fig07_error_vs_angle_{v}.png")))
    if coefficients is not None:
        out.append((f"Fig. 8 {tag}: a(θ) and b(θ), per-angle data (slope and intercept of Eq. 7 "
                    "over the radii) and the fitted curves, both methods.",
                    fig08_ab(coefficients, figures_dir / f"fig08_ab_{v}.png")))
        alpha = alpha_table(coefficients)
        if len(alpha):
            out.append((f"Fig. 9 {tag}: α(θ) data and fit, both methods.",
                        fig09_alpha(coefficients, alpha, figures_dir / f"fig09_alpha_{v}.png")))
    for stem, column, ylabel, theory, scale, title in _PER_RADIUS:
        path = fig_per_radius(s, column, ylabel, theory, f"{title} {tag}",
                              figures_dir / f"{stem}_{v}.png", scale)
        out.append((f"{title} {tag}: Theory vs Analysis 1 (basic) vs Analysis 2 (compensated, "
                    "each method), one panel per radius.", path))
    return out


def make_figures(samples: pd.DataFrame, study: Study, theta_deg: float,
                 figures_dir: Path) -> list[tuple[str, Path]]:
    """Every figure, per speed; returns (caption, path) in report order."""
    figures_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for speed, s in samples.groupby("speed_m_s"):
        out += _speed_figures(s, study.coefficients.get(speed), speed, figures_dir)
    if len(study.coefficients) > 1:
        path = fig_speeds(study.coefficients, theta_deg, figures_dir / "fig_speeds.png")
        out.append((f"a, b and α at θ = {theta_deg:g}° vs forward speed, per method.", path))
    return out
