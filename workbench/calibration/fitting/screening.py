"""Main-effects screening analysis of a two-level design: ``screening(X_coded, y, names, alpha)``.

See ``workbench.calibration.analysis`` for what the result holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy import stats

from workbench.calibration.designs import DesignCheck, design_check
from workbench.calibration.fitting import figures
from workbench.calibration.fitting.ols import (
    POINT_TOLERANCE,
    Fit,
    check_estimable,
    f_row,
    frame_to_dict,
    t_and_p,
    to_json,
    validate,
)

__all__ = ["ScreeningResult", "screening"]


@dataclass
class ScreeningResult:
    """Main-effects screening analysis. ``effects``: DataFrame indexed by factor with columns effect,
    coefficient, std_error, sum_sq, contribution_pct, t, p (response units; SS in response units^2).
    ``anova``: rows Model (the factors' joint extra SS, df k), each factor, Curvature (with centre
    runs), Residual, Cor total; columns sum_sq, df, mean_sq, F, p."""

    names: list[str]
    n_runs: int
    intercept: float
    effects: pd.DataFrame
    anova: pd.DataFrame
    curvature: dict | None
    residual_df: int
    residual_ss: float
    mse: float
    cor_total_ss: float
    r2: float
    design_check: DesignCheck
    alpha: float = 0.05
    notes: list[str] = field(default_factory=list)

    def pareto_limits(self) -> dict:
        """|t| per factor and the two significance limits, from the residual or Lenth's PSE."""
        m = len(self.names)
        if self.residual_df > 0:
            t_abs, df, basis = self.effects["t"].abs().to_numpy(), self.residual_df, "residual"
        else:
            contrasts = self.effects["coefficient"].to_numpy() * 2.0
            s0 = 1.5 * np.median(np.abs(contrasts))
            small = np.abs(contrasts)[np.abs(contrasts) < 2.5 * s0]
            pse = 1.5 * np.median(small) if small.size else float("nan")
            t_abs, df, basis = np.abs(contrasts) / pse, m / 3.0, "lenth"
        return {
            "t_abs": dict(zip(self.names, t_abs.tolist(), strict=True)),
            "df": df,
            "basis": basis,
            "t_limit": float(stats.t.ppf(1.0 - self.alpha / 2.0, df)),
            "bonferroni_limit": float(stats.t.ppf(1.0 - self.alpha / (2.0 * m), df)),
        }

    def pareto_figure(self) -> Figure:
        """|t| per factor with the t and Bonferroni limits (see ``pareto_limits``)."""
        return figures.pareto_figure(self)

    def to_dict(self) -> dict:
        return to_json(
            {
                "names": self.names,
                "n_runs": self.n_runs,
                "intercept": self.intercept,
                "effects": frame_to_dict(self.effects),
                "anova": frame_to_dict(self.anova),
                "curvature": self.curvature,
                "residual_df": self.residual_df,
                "residual_ss": self.residual_ss,
                "mse": self.mse,
                "cor_total_ss": self.cor_total_ss,
                "r2": self.r2,
                "alpha": self.alpha,
                "pareto": self.pareto_limits(),
                "design_check": self.design_check.to_dict(),
                "notes": self.notes,
            }
        )


def screening(X_coded, y, names=None, alpha: float = 0.05) -> ScreeningResult:
    """Main-effects analysis of a two-level screening design (coded -1/+1, centre runs at 0)."""
    x, yv, names = validate(X_coded, y, names)
    n, k = x.shape
    center = np.all(np.abs(x) < POINT_TOLERANCE, axis=1)
    has_curvature = bool(center.any() and (~center).any())
    columns = [np.ones(n), *x.T]
    terms = ["Intercept", *names]
    if has_curvature:
        columns.append(center.astype(float))
        terms.append("Curvature")
    design = np.column_stack(columns)
    check_estimable(design, terms, n)
    fit = Fit.ols(design, yv, terms)
    ss = fit.term_ss()
    se = fit.std_errors()
    t, p = t_and_p(fit.beta, se, fit.df_resid)
    cor_total = float(np.sum((yv - yv.mean()) ** 2))

    effect = []
    for j in range(k):
        hi, lo = x[:, j] > POINT_TOLERANCE, x[:, j] < -POINT_TOLERANCE
        effect.append(yv[hi].mean() - yv[lo].mean() if hi.any() and lo.any() else np.nan)
    sl = slice(1, 1 + k)
    effects = pd.DataFrame(
        {
            "effect": effect,
            "coefficient": fit.beta[sl],
            "std_error": se[sl],
            "sum_sq": ss[sl],
            "contribution_pct": 100.0 * ss[sl] / cor_total if cor_total > 0 else np.nan,
            "t": t[sl],
            "p": p[sl],
        },
        index=pd.Index(names, name="factor"),
    )
    curvature = None
    if has_curvature:
        curvature = {
            "coefficient": float(fit.beta[-1]),
            "sum_sq": float(ss[-1]),
            "t": float(t[-1]),
            "p": float(p[-1]),
            "center_runs": int(center.sum()),
        }
    rows = {
        "Model": f_row(
            Fit.ols(np.delete(design, sl, axis=1), yv, []).ss_resid - fit.ss_resid, k, fit.mse, fit.df_resid
        )
    }
    rows.update({term: f_row(float(ss[j]), 1, fit.mse, fit.df_resid) for j, term in enumerate(terms) if j})
    rows["Residual"] = f_row(fit.ss_resid, fit.df_resid, np.nan, 0)
    rows["Cor total"] = {"sum_sq": cor_total, "df": n - 1, "mean_sq": np.nan, "F": np.nan, "p": np.nan}
    anova = pd.DataFrame.from_dict(rows, orient="index")[["sum_sq", "df", "mean_sq", "F", "p"]]
    anova.index.name = "source"
    check = design_check(x[~center] if (~center).sum() >= 2 else x, names)
    notes = []
    if fit.df_resid == 0:
        notes.append(
            "no residual degrees of freedom: t and p are not available; the Pareto chart "
            "uses Lenth's pseudo standard error"
        )
    if not (check.balanced and check.orthogonal):
        notes.append(
            "the design is not balanced and orthogonal: coefficients are adjusted for each "
            "other (OLS), effects are raw mean differences, and the factor sums of squares "
            "are partial (type III), so they need not add up to the model sum of squares"
        )
    return ScreeningResult(
        names=names,
        n_runs=n,
        intercept=float(fit.beta[0]),
        effects=effects,
        anova=anova,
        curvature=curvature,
        residual_df=fit.df_resid,
        residual_ss=fit.ss_resid,
        mse=fit.mse,
        cor_total_ss=cor_total,
        r2=1.0 - fit.ss_resid / cor_total if cor_total > 0 else float("nan"),
        design_check=check,
        alpha=alpha,
        notes=notes,
    )
