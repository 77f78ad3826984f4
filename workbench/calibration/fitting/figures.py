"""The analyses' figures: matplotlib ``Figure`` objects built without pyplot (no GUI backend needed).

Drawn from a ``ScreeningResult`` (Pareto chart) or an ``RSMResult`` (surfaces, predicted vs actual,
residual diagnostics); the results' methods of the same names call these.
"""

from __future__ import annotations

import itertools

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

__all__ = ["pareto_figure", "predicted_vs_actual_figure", "residual_figure", "surface_figures"]


def pareto_figure(result) -> Figure:
    """Pareto chart of a ``ScreeningResult``: |t| per factor, the t limit and the Bonferroni limit."""
    lim = result.pareto_limits()
    order = sorted(lim["t_abs"], key=lambda n: -np.nan_to_num(lim["t_abs"][n]))
    values = [lim["t_abs"][n] for n in order]
    signs = [result.effects.loc[n, "coefficient"] >= 0 for n in order]
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(order, values, color=["tab:orange" if s else "tab:blue" for s in signs])
    ax.axhline(lim["t_limit"], color="k", ls="--", label=f"t limit {lim['t_limit']:.3g}")
    ax.axhline(
        lim["bonferroni_limit"],
        color="r",
        ls=":",
        label=f"Bonferroni limit {lim['bonferroni_limit']:.3g}",
    )
    basis = "residual" if lim["basis"] == "residual" else "Lenth PSE"
    ax.set_ylabel(f"|t| of effect ({basis}, df = {lim['df']:.3g})")
    ax.set_title("Pareto chart (orange: positive effect, blue: negative)")
    ax.legend()
    return fig


def _axis(result, j: int, coded: np.ndarray) -> tuple[np.ndarray, str]:
    """Real-unit axis values and label of factor ``j`` (coded when the result has no ranges)."""
    name = result.names[j]
    if result.ranges and name in result.ranges:
        low, high = result.ranges[name]
        return (low + high) / 2 + coded * (high - low) / 2, name
    return coded, f"{name} (coded)"


def surface_figures(result, points: int = 41) -> list[Figure]:
    """An ``RSMResult``'s figure per factor pair: 3-D response surface and contour map, other factors at 0."""
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3-D projection)

    figures = []
    grid = np.linspace(-1.0, 1.0, points)
    for i, j in itertools.combinations(range(len(result.names)), 2):
        gi, gj = np.meshgrid(grid, grid, indexing="ij")
        x = np.zeros((gi.size, len(result.names)))
        x[:, i], x[:, j] = gi.ravel(), gj.ravel()
        z = result.predict(x, interval=None)["predicted"].to_numpy().reshape(gi.shape)
        ai, li = _axis(result, i, gi)
        aj, lj = _axis(result, j, gj)
        fig = Figure(figsize=(11, 4.5), layout="constrained")
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        ax3.plot_surface(ai, aj, z, cmap="viridis", linewidth=0, antialiased=True)
        ax3.set_xlabel(li)
        ax3.set_ylabel(lj)
        ax3.set_zlabel(result.response)
        ax2 = fig.add_subplot(1, 2, 2)
        cs = ax2.contourf(ai, aj, z, levels=15, cmap="viridis")
        ax2.contour(ai, aj, z, levels=15, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=ax2, label=result.response)
        ax2.set_xlabel(li)
        ax2.set_ylabel(lj)
        others = [n for m, n in enumerate(result.names) if m not in (i, j)]
        rest = f" ({', '.join(others)} at 0)" if others else ""
        fig.suptitle(f"{result.names[i]} x {result.names[j]}{rest}")
        figures.append(fig)
    return figures


def predicted_vs_actual_figure(result) -> Figure:
    """Predicted against actual response of an ``RSMResult``'s design runs."""
    d = result.diagnostics
    fig = Figure(figsize=(5, 5), layout="constrained")
    ax = fig.add_subplot()
    ax.scatter(d["actual"], d["predicted"], color="tab:blue")
    lo = float(min(d["actual"].min(), d["predicted"].min()))
    hi = float(max(d["actual"].max(), d["predicted"].max()))
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set_xlabel("actual")
    ax.set_ylabel("predicted")
    ax.set_title(f"Predicted vs actual (R^2 = {result.r2:.4f})")
    return fig


def residual_figure(result) -> Figure:
    """An ``RSMResult``'s residual diagnostics as Design-Expert draws them: normal probability plot of
    the externally studentized residuals, those residuals against the predicted values, and Cook's
    distance per run."""
    d = result.diagnostics
    r = d["studentized_external"].to_numpy()
    fig = Figure(figsize=(13, 4), layout="constrained")
    ax1, ax2, ax3 = (fig.add_subplot(1, 3, i) for i in (1, 2, 3))
    ok = np.isfinite(r)
    if ok.sum() >= 2:
        order = np.sort(r[ok])
        q = stats.norm.ppf((np.arange(1, order.size + 1) - 0.375) / (order.size + 0.25))  # Blom
        ax1.plot(order, q, "o", color="tab:blue")
        lo, hi = float(min(order.min(), q.min())), float(max(order.max(), q.max()))
        ax1.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax1.set_xlabel("externally studentized residual")
    ax1.set_ylabel("normal quantile")
    ax1.set_title("Normal plot of residuals")
    ax2.scatter(d["predicted"], r, color="tab:blue")
    ax2.axhline(0.0, color="k", lw=0.8)
    if result._df_resid > 1:
        limit = float(stats.t.ppf(1 - result.alpha / (2 * len(r)), result._df_resid - 1))
        for v in (-limit, limit):
            ax2.axhline(v, color="r", ls="--", lw=0.8)
    ax2.set_xlabel("predicted")
    ax2.set_ylabel("externally studentized residual")
    ax2.set_title("Residuals vs predicted (red: Bonferroni outlier limits)")
    ax3.bar(d.index.astype(str), d["cooks_distance"], color="tab:blue")
    ax3.set_xlabel("run")
    ax3.set_ylabel("Cook's distance")
    ax3.set_title("Influence")
    return fig
