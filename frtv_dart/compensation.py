"""The compensation algorithm (Eqs. 7-9, 12-14): fits and the commanded-radius schedule.

Two definitions of the radius error epsilon are supported, each with the same Eqs. 7-9:

- ``source``: epsilon is the study's position error at theta (what its tables give and its
  Eqs. 10-13 fit), a(theta) and b(theta) of the form c2 theta^2 + c1 theta (Eqs. 12-13).
- ``radius``: epsilon is the error of the simulated turning radius at theta, R_sim - R_C, with
  a constant term added to the theta fits (the radius error does not vanish at small theta).

Then alpha(theta) (Eq. 14) is fitted from runs driven with the a, b compensation alone:
alpha(theta) = mean over radii of R_sim(theta) / R_target, as c2 theta^2 + c1 theta + c0, so
that commanding R = R_C / alpha removes the residual. Theta is in degrees, radii in mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

METHODS = ("source", "radius")
FORMS = {
    "theta2_theta": ("theta^2", "theta"),
    "theta2_theta_1": ("theta^2", "theta", "1"),
}
METHOD_FORMS = {"source": "theta2_theta", "radius": "theta2_theta_1"}
ALPHA_FORM = "theta2_theta_1"


def simulated_radius_mm(x_mm, y_mm, theta_deg) -> np.ndarray:
    """Turning radius of the path at theta: the circle that leaves the start tangent to the
    initial heading and comes closest to the position reached at heading theta.

    For such a circle of radius r the point at theta is r (1 - cos theta, sin theta); the
    least-squares r through (x, y) is (x (1 - cos theta) + y sin theta) / (2 (1 - cos theta)).
    Left turns are handled by taking |x|.
    """
    theta = np.radians(np.asarray(theta_deg, dtype=float))
    one_minus_cos = 1.0 - np.cos(theta)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (np.abs(x_mm) * one_minus_cos + np.asarray(y_mm) * np.sin(theta)) / (2.0 * one_minus_cos)


@dataclass
class CurveFit:
    """A polynomial in theta (deg) without or with a constant, and how well it fits."""

    form: str
    coefficients: list[float]
    r2: float = float("nan")
    theta_deg: list[float] = field(default_factory=list)
    data: list[float] = field(default_factory=list)
    residuals: list[float] = field(default_factory=list)

    def __call__(self, theta_deg: float | np.ndarray):
        powers = _powers(np.asarray(theta_deg, dtype=float), self.form)
        return np.tensordot(self.coefficients, powers, axes=1)

    def scalar(self, theta_deg: float) -> float:
        """Fast evaluation at one angle (called every physics step)."""
        c = self.coefficients
        if len(c) == 2:
            return (c[0] * theta_deg + c[1]) * theta_deg
        return (c[0] * theta_deg + c[1]) * theta_deg + c[2]

    def to_dict(self) -> dict:
        return {"form": self.form, "terms": list(FORMS[self.form]),
                "coefficients": list(self.coefficients), "r2": self.r2,
                "theta_deg": list(self.theta_deg), "data": list(self.data),
                "residuals": list(self.residuals)}

    @classmethod
    def from_dict(cls, d: dict) -> "CurveFit":
        if d.get("form") not in FORMS or len(d.get("coefficients", [])) != len(FORMS[d["form"]]):
            raise ValueError(f"unknown curve form {d.get('form')!r} or wrong number of coefficients")
        return cls(form=d["form"], coefficients=[float(c) for c in d["coefficients"]],
                   r2=float(d.get("r2", float("nan"))), theta_deg=list(d.get("theta_deg", [])),
                   data=list(d.get("data", [])), residuals=list(d.get("residuals", [])))


def _powers(theta: np.ndarray, form: str) -> np.ndarray:
    terms = [theta ** 2, theta] + ([np.ones_like(theta)] if form == "theta2_theta_1" else [])
    return np.stack(terms)


def _r2(data: np.ndarray, fitted: np.ndarray) -> float:
    total = float(np.sum((data - data.mean()) ** 2))
    return 1.0 - float(np.sum((data - fitted) ** 2)) / total if total > 0 else float("nan")


def fit_curve(theta_deg, values, form: str) -> CurveFit:
    """Least-squares fit of values(theta) with the given form."""
    theta = np.asarray(theta_deg, dtype=float)
    values = np.asarray(values, dtype=float)
    design = _powers(theta, form).T
    if len(theta) < design.shape[1]:
        raise ValueError(f"need at least {design.shape[1]} angles to fit {form}, got {len(theta)}")
    coefficients = np.linalg.lstsq(design, values, rcond=None)[0]
    fitted = design @ coefficients
    return CurveFit(form=form, coefficients=[float(c) for c in coefficients],
                    r2=_r2(values, fitted), theta_deg=theta.tolist(), data=values.tolist(),
                    residuals=(values - fitted).tolist())


def epsilon_mm(samples: pd.DataFrame, method: str) -> np.ndarray:
    """The radius error epsilon of each sample row (radius_mm, theta_deg, x_mm, y_mm, error_mm)."""
    if method == "source":
        return samples["error_mm"].to_numpy(dtype=float)
    return (simulated_radius_mm(samples["x_mm"], samples["y_mm"], samples["theta_deg"])
            - samples["radius_mm"].to_numpy(dtype=float))


def fit_linear_by_theta(samples: pd.DataFrame, method: str) -> pd.DataFrame:
    """Eq. 7 at each theta: epsilon = a R_C + b over the radii (R in mm).

    Args:
        samples: rows with radius_mm, theta_deg, x_mm, y_mm, error_mm (theta > 0 used).

    Returns:
        theta_deg, a, b, r2, n_radii.
    """
    data = samples[samples["theta_deg"] > 0].assign(epsilon_mm=lambda d: epsilon_mm(d, method))
    rows = []
    for theta, group in data.groupby("theta_deg"):
        radii = group["radius_mm"].to_numpy(dtype=float)
        if len(np.unique(radii)) < 2:
            continue
        a, b = np.polyfit(radii, group["epsilon_mm"].to_numpy(dtype=float), 1)
        fitted = a * radii + b
        rows.append({"theta_deg": float(theta), "a": float(a), "b": float(b),
                     "r2": _r2(group["epsilon_mm"].to_numpy(dtype=float), fitted),
                     "n_radii": int(len(np.unique(radii)))})
    return pd.DataFrame(rows, columns=["theta_deg", "a", "b", "r2", "n_radii"])


@dataclass
class MethodFit:
    """One compensation method's fitted coefficients."""

    method: str
    a: CurveFit
    b: CurveFit
    per_theta: pd.DataFrame
    alpha: CurveFit | None = None

    def commanded_radius_m(self, target_radius_m: float, theta_deg: float, use_alpha: bool) -> float:
        """Eqs. 9 and 14: R = (R_target - b) / (1 + a) / alpha, all scheduled by theta."""
        target_mm = 1000.0 * target_radius_m
        radius_mm = (target_mm - self.b.scalar(theta_deg)) / (1.0 + self.a.scalar(theta_deg))
        if use_alpha:
            if self.alpha is None:
                raise ValueError(f"method {self.method!r} has no alpha fitted")
            radius_mm /= self.alpha.scalar(theta_deg)
        return radius_mm / 1000.0


def fit_method(samples: pd.DataFrame, method: str) -> MethodFit:
    """a(theta) and b(theta) of one method from basic-law samples over several radii."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    per_theta = fit_linear_by_theta(samples, method)
    if len(per_theta) == 0:
        raise ValueError("no angle has samples at two or more radii")
    form = METHOD_FORMS[method]
    return MethodFit(method=method, a=fit_curve(per_theta["theta_deg"], per_theta["a"], form),
                     b=fit_curve(per_theta["theta_deg"], per_theta["b"], form),
                     per_theta=per_theta)


def alpha_data(samples: pd.DataFrame) -> pd.DataFrame:
    """alpha(theta) data from a, b-compensated runs: mean over radii of R_sim / R_target."""
    data = samples[samples["theta_deg"] > 0].copy()
    data["ratio"] = simulated_radius_mm(data["x_mm"], data["y_mm"], data["theta_deg"]) / data["radius_mm"]
    return (data.groupby("theta_deg")["ratio"].agg(["mean", "std", "count"]).reset_index()
            .rename(columns={"mean": "alpha", "std": "alpha_std", "count": "n_radii"}))


def fit_alpha(samples: pd.DataFrame) -> CurveFit:
    """alpha(theta) of Eq. 14 fitted as c2 theta^2 + c1 theta + c0."""
    data = alpha_data(samples)
    return fit_curve(data["theta_deg"], data["alpha"], ALPHA_FORM)


def relative_radius_error(theory_radius_mm, simulated_radius) -> np.ndarray:
    """Eq. 18: (R_theory - R_sim) / R_sim."""
    simulated_radius = np.asarray(simulated_radius, dtype=float)
    return (np.asarray(theory_radius_mm, dtype=float) - simulated_radius) / simulated_radius


def finite(value: float) -> float | None:
    """JSON-safe number."""
    return value if value is not None and math.isfinite(value) else None


COEFFICIENTS_FORMAT = "frtv-dart/coefficients"
COEFFICIENTS_VERSION = 1


@dataclass
class Coefficients:
    """Every fitted coefficient of a study, per method, with where they came from."""

    vehicle: str
    speed_m_s: float
    methods: dict[str, MethodFit]
    sources: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = {"format": COEFFICIENTS_FORMAT, "version": COEFFICIENTS_VERSION,
               "vehicle": self.vehicle, "speed_m_s": self.speed_m_s,
               "units": {"theta": "deg", "radius": "mm", "a": "1 (mm per mm)", "b": "mm",
                         "alpha": "1"},
               "equations": {"eq9": "R_C = (R_target - b(theta)) / (1 + a(theta))",
                             "eq14": "R = R_C / alpha(theta)"},
               "methods": {}, "sources": self.sources}
        for name, fit in self.methods.items():
            out["methods"][name] = {
                "epsilon": ("the study's position error at theta (mm)" if name == "source"
                            else "turning-radius error R_sim(theta) - R_C (mm)"),
                "a": fit.a.to_dict(), "b": fit.b.to_dict(),
                "alpha": fit.alpha.to_dict() if fit.alpha is not None else None,
                "per_theta": fit.per_theta.to_dict(orient="records"),
            }
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "Coefficients":
        """Parse a coefficients document (raises ValueError saying what is wrong)."""
        if d.get("format") != COEFFICIENTS_FORMAT:
            raise ValueError(f"not a coefficients file (format {d.get('format')!r})")
        if d.get("version") != COEFFICIENTS_VERSION:
            raise ValueError(f"coefficients version {d.get('version')!r} is not "
                             f"{COEFFICIENTS_VERSION}")
        methods = {}
        for name, m in d.get("methods", {}).items():
            if name not in METHODS:
                raise ValueError(f"unknown method {name!r}")
            a, b = CurveFit.from_dict(m["a"]), CurveFit.from_dict(m["b"])
            if a.form != METHOD_FORMS[name] or b.form != METHOD_FORMS[name]:
                raise ValueError(f"method {name!r} must use form {METHOD_FORMS[name]}")
            alpha = CurveFit.from_dict(m["alpha"]) if m.get("alpha") else None
            methods[name] = MethodFit(method=name, a=a, b=b, alpha=alpha,
                                      per_theta=pd.DataFrame(m.get("per_theta", [])))
        return cls(vehicle=str(d.get("vehicle")), speed_m_s=float(d.get("speed_m_s")),
                   methods=methods, sources=d.get("sources", {}))
