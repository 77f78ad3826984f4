"""Stage ``screening``: Plackett-Burman (+ centre points) over every factor; which factors go on.

Analysed by :func:`workbench.calibration.analysis.screening`. The factors significant at the plan's
``significance`` (most contributing first, capped and filled up as ``[stages.path]`` says) are
handed on in ``data["selection"]["factors"]``; the analysis object in ``objects["analysis"]``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from workbench.calibration.files import clean
from workbench.calibration.stages.base import (
    Context,
    Handovers,
    Stage,
    StageConfig,
    StageResult,
    check_matrix,
)

__all__ = ["Screening", "ScreeningStage"]


class ScreeningStage(StageConfig):
    """Plackett-Burman screening of every factor, plus centre points (seeds: ``Context.design_seeds``).

    ``matrix``: a supplied coded design (runs x factors, in the order of ``factors``) instead of the
    Plackett-Burman one.
    """

    design: Literal["plackett_burman", "supplied"] = "plackett_burman"
    center_points: int = Field(default=1, ge=0, le=20)
    matrix: list[list[float]] | None = None


class Screening(Stage):
    name = "screening"
    Config = ScreeningStage
    routes = ("doe", "surrogate")

    @classmethod
    def on_route(cls, plan) -> bool:
        """Always on the DOE route; on the surrogate route when ``[stages.surrogate] screening = true``."""
        return plan.method == "doe" or (plan.method == "surrogate" and plan.stages.surrogate.screening)

    @classmethod
    def check_plan(cls, plan) -> None:
        k = len(plan.factors)
        sc = plan.stages.screening
        if sc.design == "supplied":
            if sc.matrix is None:
                raise ValueError("@stages.screening.matrix: design = 'supplied' needs a matrix")
            check_matrix(sc.matrix, k, "stages.screening.matrix")
            runs = len(sc.matrix) + sc.center_points
        else:
            if sc.matrix is not None:
                raise ValueError("@stages.screening.matrix: only with design = 'supplied'")
            from workbench.calibration import designs

            runs = len(designs.plackett_burman(k, center_points=sc.center_points))
        if runs < k + 1:
            raise ValueError(
                f"@stages.screening.matrix: {runs} runs cannot estimate {k + 1} terms "
                f"(intercept + {k} main effects); give at least {k + 1} runs"
            )

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        from workbench.calibration import analysis, designs

        plan, sc, names = ctx.plan, self.config(ctx.plan), ctx.names
        k = len(names)
        if sc.design == "supplied":
            coded = np.vstack([np.asarray(sc.matrix, float), np.zeros((sc.center_points, k))])
        else:
            coded = designs.plackett_burman(k, center_points=sc.center_points)
        ranges = {f.name: (f.low, f.high) for f in plan.factors}
        real = designs.to_real(coded, ranges)
        rows = [dict(zip(names, r, strict=True)) for r in real]
        results = ctx.simulate(self.name, rows, ctx.design_seeds(coded))
        y = np.array([r["response"] for r in results])
        result = analysis.screening(coded, y, names, alpha=plan.significance)
        data = {
            "design": {
                "kind": sc.design,
                "center_points": sc.center_points,
                "coded": coded,
                "ranges": ranges,
            },
            "runs": ctx.table(names, coded, rows, results),
            "analysis": result.to_dict(),
            "selection": select(plan, names, result),
        }
        ctx.save(self.name, data["runs"], data)
        return StageResult(clean(data), objects={"analysis": result})

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        sel = result.data["selection"]
        runs = pd.DataFrame(result.data["runs"])
        return [
            *report.screening_sections(result.objects["analysis"]),
            report.Section(
                "Factors taken forward",
                f"{sel['factors']}: {sel['rule']}.",
                tables={"screening_runs": runs},
            ),
        ]


def select(plan, names: list[str], result) -> dict:
    """The factors the path takes: named in ``[stages.path]``, or chosen from the screening ``result``."""
    path = plan.stages.path
    eff = result.effects
    if path.factors is not None:
        return {"factors": list(path.factors), "rule": "named in stages.path.factors", "significant": []}
    p = eff["p"].to_numpy(dtype=float)
    contrib = eff["contribution_pct"].to_numpy(dtype=float)
    order = sorted(range(len(names)), key=lambda j: -np.nan_to_num(contrib[j], nan=-1.0))
    alpha = plan.significance
    significant = [names[j] for j in order if np.isfinite(p[j]) and p[j] < alpha]
    if not np.any(np.isfinite(p)):  # saturated design: Lenth's method on the Pareto chart
        lim = result.pareto_limits()
        significant = [names[j] for j in order if lim["t_abs"][names[j]] > lim["t_limit"]]
        basis = "Lenth pseudo standard error (no residual degrees of freedom)"
    else:
        basis = f"p < {alpha:g} (residual df {result.residual_df})"
    chosen = significant[: path.max_factors]
    filled = []
    for j in order:
        if len(chosen) >= path.min_factors:
            break
        if names[j] not in chosen:
            chosen.append(names[j])
            filled.append(names[j])
    chosen.sort(key=names.index)
    rule = f"significant by {basis}, at most {path.max_factors}"
    if filled:
        rule += f"; {filled} added by contribution to reach {path.min_factors} (not significant)"
    return {"factors": chosen, "significant": significant, "filled_by_contribution": filled, "rule": rule}
