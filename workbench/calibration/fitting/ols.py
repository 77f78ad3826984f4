"""What the screening and response-surface analyses share: input checks, the OLS fit, ANOVA rows.

``Fit.ols(design, y, terms)`` fits by statsmodels' OLS and keeps what the reports need: coefficients,
(X'X)^-1, residuals, residual df and mean square, type III term sums of squares. ``to_json`` makes
results plain JSON (NaN to None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.regression.linear_model import OLS

from workbench.calibration.designs import DesignCheck

__all__ = [
    "POINT_TOLERANCE",
    "Fit",
    "check_estimable",
    "f_row",
    "frame_to_dict",
    "pure_error",
    "replicate_groups",
    "t_and_p",
    "to_json",
    "validate",
]

#: coded rows closer than this are the same design point (replicates)
POINT_TOLERANCE = 1e-9


def to_json(value):
    """Plain JSON-able value: numpy scalars to Python, NaN/inf to None, recursively."""
    if isinstance(value, dict):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_json(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, DesignCheck):
        return to_json(value.to_dict())
    return value


def frame_to_dict(frame: pd.DataFrame) -> dict:
    """{row: {column: value}} with NaN as None."""
    return to_json({str(i): dict(row) for i, row in frame.iterrows()})


def validate(X, y, names) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Coded design (n, k) and response (n,) as float arrays and the factor names, or a clear error."""
    x = np.asarray(X, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    yv = np.asarray(y, dtype=float).ravel()
    if x.ndim != 2:
        raise ValueError(f"X_coded must be 2-D (runs, factors), got shape {x.shape}")
    if names is None:
        names = [f"X{i + 1}" for i in range(x.shape[1])]
    names = [str(n) for n in names]
    if len(names) != x.shape[1]:
        raise ValueError(f"names has {len(names)} entries but X_coded has {x.shape[1]} columns")
    if len(set(names)) != len(names):
        raise ValueError(f"factor names must be unique, got {names}")
    if yv.size != x.shape[0]:
        raise ValueError(f"y has {yv.size} values but X_coded has {x.shape[0]} runs")
    for arr, what in ((x, "X_coded"), (yv[:, None], "y")):
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            row, col = bad[0]
            where = f"column {names[col]}" if what == "X_coded" else "the response"
            raise ValueError(f"{what} run {row + 1}, {where}: not a finite number")
    return x, yv, names


def check_estimable(design: np.ndarray, terms: list[str], n_runs: int) -> None:
    """Raise a clear error when the model cannot be fitted: too few runs, or an aliased term."""
    p = design.shape[1]
    if n_runs < p:
        raise ValueError(
            f"the design has {n_runs} runs but the model has {p} terms ({', '.join(terms)}): "
            f"at least {p} runs are needed"
        )
    for j in range(1, p + 1):
        if np.linalg.matrix_rank(design[:, :j]) < j:
            raise ValueError(
                f"term {terms[j - 1]} cannot be estimated from this design: its column is a linear "
                f"combination of the terms before it (aliased)"
            )


def replicate_groups(x: np.ndarray) -> np.ndarray:
    """Group label per run: runs with the same coded point share a label."""
    keys = np.round(x / POINT_TOLERANCE).astype(np.int64) if x.size else x
    _, labels = np.unique(keys, axis=0, return_inverse=True)
    return labels.ravel()


def pure_error(x: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """Pure-error sum of squares and df from the replicated design points."""
    labels = replicate_groups(x)
    ss, df = 0.0, 0
    for g in np.unique(labels):
        yg = y[labels == g]
        ss += float(np.sum((yg - yg.mean()) ** 2))
        df += yg.size - 1
    return ss, df


@dataclass
class Fit:
    """OLS internals shared by both analyses."""

    design: np.ndarray  # (n, p) model matrix
    terms: list[str]
    beta: np.ndarray  # (p,)
    xtx_inv: np.ndarray  # (p, p)
    fitted: np.ndarray
    resid: np.ndarray
    df_resid: int
    ss_resid: float
    mse: float  # NaN when df_resid == 0

    @classmethod
    def ols(cls, design: np.ndarray, y: np.ndarray, terms: list[str]) -> Fit:
        res = OLS(y, design).fit()
        xtx_inv = np.linalg.inv(design.T @ design)
        df_resid = design.shape[0] - design.shape[1]
        ss_resid = float(np.sum(res.resid**2))
        mse = ss_resid / df_resid if df_resid > 0 else float("nan")
        return cls(
            design,
            terms,
            np.asarray(res.params),
            xtx_inv,
            np.asarray(res.fittedvalues),
            np.asarray(res.resid),
            df_resid,
            ss_resid,
            mse,
        )

    def term_ss(self) -> np.ndarray:
        """Type III (partial) SS of every single-df term: b_j^2 / [(X'X)^-1]_jj."""
        return self.beta**2 / np.diag(self.xtx_inv)

    def std_errors(self) -> np.ndarray:
        return np.sqrt(self.mse * np.diag(self.xtx_inv))


def t_and_p(beta: np.ndarray, se: np.ndarray, df: int) -> tuple[np.ndarray, np.ndarray]:
    """t values and two-sided p values of coefficients (NaN without residual df)."""
    if df <= 0:
        nan = np.full(beta.shape, np.nan)
        return nan, nan.copy()
    t = beta / se
    return t, 2.0 * stats.t.sf(np.abs(t), df)



def f_row(ss: float, df: int, mse_den: float, df_den: int) -> dict:
    """One ANOVA row: sum_sq, df, mean_sq, F against ``mse_den`` (df ``df_den``) and p."""
    ms = ss / df if df > 0 else np.nan
    if df > 0 and df_den > 0 and np.isfinite(mse_den) and mse_den > 0:
        f = ms / mse_den
        p = float(stats.f.sf(f, df, df_den))
    else:
        f = p = np.nan
    return {"sum_sq": ss, "df": df, "mean_sq": ms, "F": f, "p": p}
