"""Stage ``optimise``: desirability to the target on the fitted response surface, inside its box.

:func:`workbench.calibration.optimize.desirability_target` on the ``rsm`` stage's model; hands on
``data["values"]`` (the optimum, the factors not taken forward at their centres) and
``objects["optimum"]``.
"""

from __future__ import annotations

from typing import Literal

from workbench.calibration.files import clean, write_json
from workbench.calibration.stages.base import Context, Handovers, Stage, StageConfig, StageResult

__all__ = ["Optimise", "OptimiseStage"]


class OptimiseStage(StageConfig):
    """Desirability (Derringer-Suich, target-is-best) on the fitted model, inside the coded box."""

    method: Literal["desirability"] = "desirability"


class Optimise(Stage):
    name = "optimise"
    Config = OptimiseStage

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        from workbench.calibration import optimize

        model = done["rsm"].objects["model"]
        tol = ctx.target * ctx.tolerance_pct / 100.0
        opt = optimize.desirability_target(model, ctx.target, tolerance=tol)
        values = {**ctx.centre(), **opt.real}
        data = {"optimum": opt.to_dict(), "values": values}
        write_json(ctx.out / f"{self.name}.json", clean(data))
        return StageResult(clean(data), objects={"optimum": opt, "model": model})

    def sections(self, result: StageResult) -> list:
        from workbench.calibration import report

        return report.optimum_sections(result.objects["model"], result.objects["optimum"])
