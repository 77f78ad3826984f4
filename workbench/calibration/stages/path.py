"""Stage ``path``: equal-step or steepest-ascent path over the factors the screening chose.

The other factors stay at the centre of their ranges; the point closest to the target is the best
(``data["best"]``), and ``data["step_real"]`` the step of each factor in real units (the response
surface's half-width).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from workbench.calibration.files import clean
from workbench.calibration.stages.base import Context, Handovers, Stage, StageConfig, StageResult

__all__ = ["PathStage", "TargetPath"]


class PathStage(StageConfig):
    """The path towards the target along the factors the screening found significant.

    ``equal_step`` (the paper's Table 6): ``steps`` equal steps across each factor's whole range, from
    the end that gives the lower response to the one that gives the higher (by the sign of its
    screening effect). ``steepest_ascent``: from the centre, proportional to the screening
    coefficients, the largest moving ``step`` coded units per step, towards the target; points that
    leave a factor's range are dropped (the range is the physically measured interval).
    ``factors``: names to use instead of the screening's choice. The choice otherwise: the factors
    significant at ``significance``, most contributing first, at most ``max_factors``; if fewer than
    ``min_factors`` are significant, the next largest contributions fill up (and the report says so).
    """

    method: Literal["equal_step", "steepest_ascent"] = "equal_step"
    steps: int = Field(default=5, ge=2, le=50)
    step: float = Field(default=0.4, gt=0, le=2, description="coded units per step (steepest_ascent)")
    factors: list[str] | None = None
    min_factors: int = Field(default=3, ge=1)
    max_factors: int = Field(default=3, ge=1)

    @model_validator(mode="after")
    def _counts(self) -> PathStage:
        if self.min_factors > self.max_factors:
            raise ValueError(f"@min_factors: {self.min_factors} is above max_factors {self.max_factors}")
        return self

    def selection_sizes(self, k: int) -> tuple[int, int]:
        """The fewest and the most factors the path may take out of ``k``."""
        if self.factors is not None:
            return len(self.factors), len(self.factors)
        return min(self.min_factors, k), min(self.max_factors, k)


class TargetPath(Stage):
    name = "path"
    Config = PathStage

    @classmethod
    def check_plan(cls, plan) -> None:
        names = [f.name for f in plan.factors]
        path = plan.stages.path
        if path.factors is not None:
            unknown = [n for n in path.factors if n not in names]
            if unknown:
                raise ValueError(f"@stages.path.factors: {unknown} not among the factors {names}")
            if len(set(path.factors)) != len(path.factors) or not path.factors:
                raise ValueError("@stages.path.factors: name each factor once, at least one")

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        from workbench.calibration import designs

        plan, st = ctx.plan, self.config(ctx.plan)
        screening = done["screening"].data
        chosen = screening["selection"]["factors"]
        effects = screening["analysis"]["effects"]
        centre = ctx.centre()
        factors = {n: plan.factor(n) for n in chosen}
        if st.method == "equal_step":
            # from the end of each range that lowers the response to the end that raises it
            start, stop = {}, {}
            for n, f in factors.items():
                up = (effects[n]["effect"] or 0.0) >= 0.0
                start[n], stop[n] = (f.low, f.high) if up else (f.high, f.low)
            frame = designs.equal_step_path(start, stop, st.steps)
            step_real = {n: abs(stop[n] - start[n]) / st.steps for n in chosen}
            dropped = 0
        else:
            coefs = {n: effects[n]["coefficient"] for n in chosen}
            # where the path starts: the centre runs' mean (the intercept is the factorial runs' mean,
            # which differs from the centre by the curvature)
            centre_runs = [r["response_N"] for r in screening["runs"]
                           if all(abs(r[f"{n}_coded"]) < 1e-12 for n in ctx.names)]
            centre_y = float(np.mean(centre_runs)) if centre_runs else screening["analysis"]["intercept"]
            ranges = {n: (factors[n].low, factors[n].high) for n in chosen}
            frame = designs.steepest_ascent_path(
                coefs, ranges, st.step, st.steps, ascent=ctx.target >= centre_y
            )
            inside = np.ones(len(frame), bool)
            for n in chosen:
                inside &= (frame[n] >= factors[n].low - 1e-12) & (frame[n] <= factors[n].high + 1e-12)
            first_out = int(np.argmin(inside)) if not inside.all() else len(frame)
            dropped = len(frame) - first_out
            frame = frame.iloc[:first_out]
            bmax = max(abs(c) for c in coefs.values())
            # coded step of each factor along the path (at least a quarter of the largest one, so
            # the response-surface box never collapses), in real units
            step_real = {
                n: max(abs(st.step * coefs[n] / bmax), 0.25 * st.step)
                * 0.5
                * (factors[n].high - factors[n].low)
                for n in chosen
            }
        rows = [{**centre, **{n: float(frame.iloc[i][n]) for n in chosen}} for i in range(len(frame))]
        if len(rows) < 2:
            raise RuntimeError(
                f"the {st.method} path leaves the factor ranges after {len(rows)} point(s); "
                "use a smaller stages.path.step"
            )
        seeds = [ctx.common_seeds() for _ in rows]
        results = ctx.simulate(self.name, rows, seeds)
        errors = [abs(r["response"] - ctx.target) for r in results]
        best = int(np.argmin(errors))
        data = {
            "method": st.method,
            "factors": chosen,
            "step_real": step_real,
            "points_dropped_outside_ranges": dropped,
            "runs": ctx.table(chosen, [None] * len(rows), rows, results),
            "best_run": best + 1,
            "best": rows[best],
        }
        ctx.save(self.name, data["runs"], data)
        return StageResult(clean(data))

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        p = result.data
        return [
            report.Section(
                f"Path ({p['method']})",
                f"Best point: run {p['best_run']}.",
                tables={"path_runs": pd.DataFrame(p["runs"])},
            )
        ]
