"""Stage ``rsm``: a response-surface design around the best path point, full quadratic model.

Box-Behnken, central composite or a supplied coded design; the neighbouring path points are -1 and
+1 (the box is shifted inwards where it would leave a factor's range). The fitted
:class:`workbench.calibration.analysis.RSMResult` is handed on in ``objects["model"]``.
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

__all__ = ["ResponseSurface", "RsmStage", "quadratic_terms", "rsm_runs"]


class RsmStage(StageConfig):
    """Response surface around the best path point: the path's neighbouring points are -1 and +1.

    The coded half-width of each factor is one path step (``half_width_steps`` steps). The box is
    shifted inwards where it would leave a factor's range. ``box_behnken`` needs 3 or more factors;
    ``central_composite`` uses ``alpha`` and ``face`` (default faced: star points on the box, so no
    run leaves it). ``matrix``: a supplied coded design instead (runs x selected factors).
    """

    design: Literal["box_behnken", "central_composite", "supplied"] = "box_behnken"
    center_points: int = Field(default=5, ge=0, le=30)
    half_width_steps: float = Field(default=1.0, gt=0, le=5)
    alpha: Literal["rotatable", "orthogonal"] = "rotatable"
    face: Literal["circumscribed", "inscribed", "faced"] = "faced"
    matrix: list[list[float]] | None = None


def quadratic_terms(k: int) -> int:
    """Number of terms of a full quadratic model in k factors: 1 + 2k + k(k-1)/2."""
    return 1 + 2 * k + k * (k - 1) // 2


def rsm_runs(rsm: RsmStage, k: int) -> int:
    """Number of runs of the response-surface design for k factors (centre points included)."""
    if rsm.design == "supplied":
        return len(rsm.matrix or []) + rsm.center_points
    from workbench.calibration import designs

    if rsm.design == "box_behnken":
        return len(designs.box_behnken(k, center_points=rsm.center_points))
    return len(designs.central_composite(k, (rsm.center_points, 0), alpha=rsm.alpha, face=rsm.face))


class ResponseSurface(Stage):
    name = "rsm"
    Config = RsmStage

    @classmethod
    def check_plan(cls, plan) -> None:
        path = plan.stages.path
        n_sel_min, n_sel_max = path.selection_sizes(len(plan.factors))
        rsm = plan.stages.rsm
        if rsm.design == "box_behnken" and n_sel_min < 3:
            raise ValueError(
                f"@stages.rsm.design: a Box-Behnken design needs 3 or more factors, but the path may "
                f"select {n_sel_min}; use central_composite, or raise stages.path.min_factors to 3"
            )
        if rsm.design == "supplied":
            if rsm.matrix is None:
                raise ValueError("@stages.rsm.matrix: design = 'supplied' needs a matrix")
            if path.factors is None:
                raise ValueError("@stages.path.factors: a supplied rsm matrix needs the factors named")
            check_matrix(rsm.matrix, len(path.factors), "stages.rsm.matrix")
        elif rsm.matrix is not None:
            raise ValueError("@stages.rsm.matrix: only with design = 'supplied'")
        if rsm.design == "central_composite" and n_sel_min < 2:
            raise ValueError(
                f"@stages.rsm.design: a central composite design needs 2 or more factors, but the path "
                f"may select {n_sel_min}; raise stages.path.min_factors to 2"
            )
        for n_sel in range(n_sel_min, n_sel_max + 1):
            runs = rsm_runs(rsm, n_sel)
            terms = quadratic_terms(n_sel)
            if runs < terms + 1:
                raise ValueError(
                    f"@stages.rsm: the {rsm.design} design for {n_sel} factors has {runs} runs, fewer "
                    f"than the {terms} terms of the quadratic model plus one for the residual; "
                    "add centre points or runs"
                )

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        from workbench.calibration import analysis, designs

        plan, st = ctx.plan, self.config(ctx.plan)
        path = done["path"].data
        chosen = path["factors"]
        k = len(chosen)
        ranges, shifted = {}, []
        for n in chosen:
            f = plan.factor(n)
            half = min(st.half_width_steps * path["step_real"][n], 0.5 * (f.high - f.low))
            c = min(max(path["best"][n], f.low + half), f.high - half)
            if abs(c - path["best"][n]) > 1e-12 * max(1.0, abs(c)):
                shifted.append(n)
            ranges[n] = (c - half, c + half)
        if st.design == "box_behnken":
            coded = designs.box_behnken(k, center_points=st.center_points)
        elif st.design == "central_composite":
            coded = designs.central_composite(k, (st.center_points, 0), alpha=st.alpha, face=st.face)
        else:
            coded = np.vstack([np.asarray(st.matrix, float), np.zeros((st.center_points, k))])
        real = designs.to_real(coded, ranges)
        base = {**ctx.centre()}
        rows = [{**base, **dict(zip(chosen, r, strict=True))} for r in real]
        results = ctx.simulate(self.name, rows, ctx.design_seeds(coded))
        y = np.array([r["response"] for r in results])
        model = analysis.rsm(coded, y, chosen, ranges=ranges, alpha=plan.significance)
        models = {}
        if len(ctx.targets) > 1:  # one surface per target response, on the same runs
            for t in ctx.targets:
                yt = np.array([r["targets"][t.name] for r in results])
                models[t.name] = analysis.rsm(coded, yt, chosen, ranges=ranges, alpha=plan.significance,
                                              response=t.name)
        data = {
            "design": {
                "kind": st.design,
                "center_points": st.center_points,
                "coded": coded,
                "ranges": ranges,
                "centre": {n: 0.5 * sum(ranges[n]) for n in chosen},
                "shifted_inside_ranges": shifted,
            },
            "runs": ctx.table(chosen, coded, rows, results),
            "model": model.to_dict(),
        }
        if models:
            data["models"] = {n: m.to_dict() for n, m in models.items()}
            for row, res in zip(data["runs"], results, strict=True):
                row.update({f"{n}_value": v for n, v in res["targets"].items()})
        ctx.save(self.name, data["runs"], data)
        return StageResult(clean(data), objects={"model": model, "models": models})

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        return [
            report.Section("Response-surface design", tables={"rsm_runs": pd.DataFrame(result.data["runs"])}),
            *report.rsm_sections(result.objects["model"]),
        ]
