"""Stage ``bracket``: does the target lie within reach of the factor ranges at all? (at most 4 runs)

Before any design stage, the corners of the factor box are simulated as a two-level factorial in two
factor groups (group screening): the factors are split into group A (the first half, in the plan's
order) and group B (the rest), and the runs are all-low, all-high, then, only if those two do not
bracket the target, A high / B low and A low / B high. The target is bracketed when it lies between
the lowest and the highest response (within the plan's tolerance): by continuity some setting in the
box then meets it. When it is not, the calibration stops here, in seconds rather than after the whole
design, and says by how much the target lies outside, and which group of factors, moved which way,
changed the response most (the factors to widen first). Effects within a group of opposite signs can
cancel, so an unbracketed target is reported as out of reach of these corners, not proven out of reach
of the box; ``enabled = false`` skips the stage.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from workbench.calibration.files import clean
from workbench.calibration.stages.base import Context, Handovers, Stage, StageConfig, StageResult

__all__ = ["Bracket", "BracketStage", "group_corners"]


class BracketStage(StageConfig):
    """``enabled``: run the bracket before the design stages (default true); ``stop_if_outside``: end the
    calibration when the target is not bracketed (default true; false only reports it)."""

    enabled: bool = True
    stop_if_outside: bool = True
    runs: int = Field(default=4, ge=2, le=4, description="at most this many corner runs (2 or 4)")


def group_corners(k: int) -> tuple[np.ndarray, list[int], list[int]]:
    """The four group-factorial corners (4, k) in coded units (all low, all high, A+B-, A-B+) and the
    factor indices of groups A (the first ceil(k/2)) and B (the rest)."""
    a = list(range((k + 1) // 2))
    b = list(range((k + 1) // 2, k))
    corners = -np.ones((4, k))
    corners[1] = 1.0
    corners[2, a] = 1.0
    corners[3, b] = 1.0
    return corners, a, b


class Bracket(Stage):
    name = "bracket"
    Config = BracketStage
    routes = ("doe", "surrogate")

    def applies(self, ctx: Context, done: Handovers) -> bool:
        return self.config(ctx.plan).enabled

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        from workbench.calibration import designs

        cfg, names = self.config(ctx.plan), ctx.names
        k = len(names)
        corners, group_a, group_b = group_corners(k)
        ranges = {f.name: (f.low, f.high) for f in ctx.plan.factors}
        real = designs.to_real(corners, ranges)
        rows = [dict(zip(names, r, strict=True)) for r in real]
        seeds = [ctx.common_seeds()] * 4
        results = ctx.simulate(self.name, rows[:2], seeds[:2])
        tol = ctx.tolerance_pct / 100.0 * ctx.target
        if cfg.runs == 4 and not _brackets([r["response"] for r in results], ctx.target, tol):
            results += ctx.simulate(f"{self.name}_groups", rows[2:], seeds[2:])
        y = np.array([r["response"] for r in results])
        n = len(results)
        low, high = float(y.min()), float(y.max())
        bracketed = _brackets(y, ctx.target, tol)
        groups = {"A": [names[j] for j in group_a], "B": [names[j] for j in group_b]}
        effects = _group_effects(y) if n == 4 else {"all": float(y[1] - y[0])}
        data = {
            "runs": ctx.table(names, corners[:n], rows[:n], results),
            "groups": groups,
            "group_effects_N": effects,
            "response_range_N": [low, high],
            "bracketed": bracketed,
            "simulations": n,
        }
        stop = None
        if not bracketed:
            data["advice"] = _advice(ctx, y, effects, groups)
            stop = data["advice"] if cfg.stop_if_outside else None
        ctx.save(self.name, data["runs"], data)
        return StageResult(clean(data), stop=stop)

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        d = result.data
        low, high = d["response_range_N"]
        text = (
            f"{d['simulations']} corner runs gave {low:.3f} to {high:.3f} N; the target is "
            f"{'bracketed' if d['bracketed'] else 'not bracketed: ' + d['advice']}"
        )
        return [report.Section("Bracket", text, tables={"bracket_runs": pd.DataFrame(d["runs"])})]


def _brackets(y, target: float, tol: float) -> bool:
    y = np.asarray(y, dtype=float)
    return bool(y.min() - tol <= target <= y.max() + tol)


def _group_effects(y: np.ndarray) -> dict[str, float]:
    """Main effects (N, high minus low) of groups A and B and their interaction from the 2^2 corners
    (all low, all high, A+B-, A-B+)."""
    ll, hh, hl, lh = y
    return {
        "A": float((hh + hl - lh - ll) / 2.0),
        "B": float((hh + lh - hl - ll) / 2.0),
        "AB": float((hh + ll - hl - lh) / 2.0),
    }


def _advice(ctx: Context, y: np.ndarray, effects: dict[str, float], groups: dict[str, list[str]]) -> str:
    """By how much the target lies outside the corner responses, and which factors to widen which way."""
    above = ctx.target > y.max()
    nearest = float(y.max() if above else y.min())
    gap_pct = ctx.error_pct(nearest)
    direction = "raise" if above else "lower"
    main = {g: e for g, e in effects.items() if g in groups}
    if main:
        group = max(main, key=lambda g: abs(main[g]))
        way = "upwards" if (main[group] > 0) == above else "downwards"
        factors = f"group {group} ({', '.join(groups[group])}), whose effect is {main[group]:+.3f} N"
    else:
        group_all = [*groups["A"], *groups["B"]]
        way = "upwards" if (effects["all"] > 0) == above else "downwards"
        factors = f"the factors ({', '.join(group_all)}; all high minus all low: {effects['all']:+.3f} N)"
    return (
        f"the target is out of reach: the {'highest' if above else 'lowest'} corner response "
        f"({nearest:.3f} N, {ctx.measurement_model}) is {abs(gap_pct):.1f} % {'below' if above else 'above'} "
        f"the target {ctx.target:g} N, so no setting at these corners can {direction} the force to it. Widen "
        f"the ranges {way} first for {factors}; or check the particle model and the measurement model"
    )
