"""Screening and response-surface analysis of designed experiments, as Design-Expert reports them.

Public API (stable; the calibration runner and ``workbench analyze`` build on it):

- ``screening(X_coded, y, names, alpha=0.05) -> ScreeningResult``: main-effects model of a two-level
  design (Plackett-Burman, fractional factorial), fitted by OLS (statsmodels). Per factor:
  ``effect`` = mean response at +1 minus mean response at -1, ``coefficient`` (OLS, coded units),
  ``sum_sq`` (type III / partial sum of squares, b^2 / [(X'X)^-1]_jj), ``contribution_pct``
  (sum_sq / corrected total SS x 100), ``std_error``, ``t`` and ``p`` when residual degrees of
  freedom exist (NaN otherwise). Centre runs (every factor 0) add a ``Curvature`` term. The design
  check (``designs.design_check``) travels with the result. For an orthogonal, balanced design
  coefficient = effect / 2 and the factor SS add up to the model SS; when the design check fails they
  do not, and the result says what the data give, not what an orthogonal design would.
  ``anova``: Model (the factors' joint extra SS), each factor, Curvature, Residual, Cor total.
  ``pareto_figure()`` draws |t| per factor with the t limit and the Bonferroni limit; with no residual
  degrees of freedom the t values use Lenth's pseudo standard error (df = m / 3), as is usual for
  saturated screening designs.
- ``rsm(X_coded, y, names, ranges=None, alpha=0.05, terms=None, response="response") -> RSMResult``:
  full quadratic model in coded units by OLS (``terms``: a reduced model, a subset of the term
  names). Coefficients are named ``Intercept``, ``X2``, ``X2*X4``, ``X2^2`` after the column names.
  ``anova`` rows: each term, ``Model``, ``Residual``, ``Lack of fit``, ``Pure error``, ``Cor total``;
  columns ``sum_sq``, ``df``, ``mean_sq``, ``F``, ``p``. Term rows are type III sums of squares
  (each term's extra SS given every other term), as Design-Expert reports them; with the intercept
  in the model they do not depend on whether the squares are centred. Lack of fit is tested
  against pure error from replicated design points; without replicates (or with no lack-of-fit df)
  those entries are NaN and ``notes`` says why. Fit statistics: ``r2``, ``adj_r2``, ``pred_r2``
  (1 - PRESS / SS_total), ``adeq_precision`` (Design-Expert: (max yhat - min yhat) / sqrt(p MSE / n)),
  ``cv_pct`` (100 sqrt(MSE) / mean y), ``std_dev`` (sqrt(MSE)). ``diagnostics`` per run: actual,
  predicted, residual, leverage, internally and externally studentized residuals, Cook's distance.
  ``equation(actual=False)`` and ``actual_coefficients()`` (the model in real units, needs ranges),
  ``predict(X_coded, interval="prediction"|"confidence"|None)``, ``surface_figures()`` (3-D surface and
  contour map for every factor pair, the other factors at 0), ``predicted_vs_actual_figure()`` and
  ``residual_figure()`` (normal plot, residuals vs predicted, Cook's distance).

Every result has ``to_dict()`` giving plain JSON-able values (NaN becomes None).
Figures are matplotlib ``Figure`` objects built without pyplot (no GUI backend needed).

The code lives in ``workbench.calibration.fitting``, one module per idea: ``ols`` (input checks, the
OLS fit and ANOVA rows both analyses share), ``screening``, ``surface`` (the quadratic model) and
``figures``. This module is their public face.
"""

from __future__ import annotations

from workbench.calibration.fitting.ols import POINT_TOLERANCE, frame_to_dict
from workbench.calibration.fitting.ols import to_json as _json  # noqa: F401  (workbench analyze uses it)
from workbench.calibration.fitting.screening import ScreeningResult, screening
from workbench.calibration.fitting.surface import (
    RSMResult,
    quadratic_matrix,
    quadratic_terms,
    real_point,
    rsm,
)

__all__ = [
    "POINT_TOLERANCE",
    "RSMResult",
    "ScreeningResult",
    "frame_to_dict",
    "quadratic_matrix",
    "quadratic_terms",
    "real_point",
    "rsm",
    "screening",
]
