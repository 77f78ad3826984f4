"""Stage ``optimise``: desirability to the target on the fitted response surface, inside its box.

:func:`workbench.calibration.optimize.desirability_target` on the ``rsm`` stage's model; hands on
``data["values"]`` (the optimum, the factors not taken forward at their centres),
``data["solution_set"]`` (:func:`solution_set`: a sample of the settings the model predicts within
the tolerance of the target, the calibration's non-uniqueness, copied into the new card's evidence)
and ``objects["optimum"]``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from workbench.calibration.files import clean, write_json
from workbench.calibration.stages.base import Context, Handovers, Stage, StageConfig, StageResult

__all__ = [
    "MAX_SOLUTION_SAMPLES",
    "SOLUTION_CANDIDATES_LOG2",
    "SOLUTION_SEED",
    "Optimise",
    "OptimiseStage",
    "solution_set",
]

#: at most this many settings are kept in ``solution_set["samples"]``
MAX_SOLUTION_SAMPLES = 50
#: the candidate set is 2**SOLUTION_CANDIDATES_LOG2 scrambled Sobol points over the rsm box
SOLUTION_CANDIDATES_LOG2 = 12
#: the Sobol scrambling seed of the candidate set (fixed: the same model gives the same set)
SOLUTION_SEED = 0


class OptimiseStage(StageConfig):
    """Desirability (Derringer-Suich, target-is-best) on the fitted model, inside the coded box."""

    method: Literal["desirability"] = "desirability"


def solution_set(ctx: Context, model) -> dict:
    """The settings the quadratic model predicts within the tolerance of the target (the contract of
    ``calibration.extra["solution_set"]``, docs/interfaces.md).

    ``model``: the rsm stage's ``analysis.RSMResult`` (coded units, with the box's real ranges).
    Candidates: 2**12 scrambled Sobol points (scipy.stats.qmc, seed :data:`SOLUTION_SEED`) over the
    coded box [-1, 1]^k. Each is predicted by statsmodels' OLS of the same model matrix
    (``get_prediction(...).summary_frame``: ``mean`` and ``mean_se``, the standard error of the
    predicted mean); those with |predicted - target| <= tolerance count (``sample_count``), the first
    :data:`MAX_SOLUTION_SAMPLES` of them in draw order are ``samples`` (a Sobol prefix is itself
    spread over the box). Values are real (SI, the factors' card units).
    """
    from scipy.stats import qmc
    from statsmodels.regression.linear_model import OLS

    from workbench.calibration import designs

    names = list(model.names)
    if not model.ranges:
        raise ValueError("solution_set: the response-surface model has no factor ranges (its box)")
    k = len(names)
    unit = qmc.Sobol(k, scramble=True, seed=SOLUTION_SEED).random_base2(SOLUTION_CANDIDATES_LOG2)
    coded = 2.0 * unit - 1.0
    fit = OLS(model.y, model.model_matrix(model.x_coded)).fit()
    frame = fit.get_prediction(model.model_matrix(coded)).summary_frame(alpha=model.alpha)
    predicted = frame["mean"].to_numpy()
    se_mean = frame["mean_se"].to_numpy()
    tol = ctx.target * ctx.tolerance_pct / 100.0
    inside = np.flatnonzero(np.abs(predicted - ctx.target) <= tol)
    kept = inside[:MAX_SOLUTION_SAMPLES]
    real = designs.to_real(coded[kept], model.ranges) if kept.size else np.zeros((0, k))
    samples = [
        {
            "values": dict(zip(names, (float(v) for v in real[j]), strict=True)),
            "predicted_N": float(predicted[i]),
            "predicted_sd_N": float(se_mean[i]),
        }
        for j, i in enumerate(kept)
    ]
    residual_sd = float(np.sqrt(fit.scale)) if fit.df_resid > 0 else float("nan")
    return clean(
        {
            "model": "quadratic_rsm",
            "factors": names,
            "paths": {n: ctx.plan.factor(n).paths for n in names},
            "target_N": ctx.target,
            "tolerance_pct": ctx.tolerance_pct,
            "measurement_model": ctx.measurement_model,
            "samples": samples,
            "sample_count": int(inside.size),
            "candidates": int(len(coded)),
            "box": {n: list(model.ranges[n]) for n in names},
            "residual_sd_N": residual_sd,
            "note": (
                f"{len(coded)} scrambled Sobol points (scipy.stats.qmc, seed {SOLUTION_SEED}) over the "
                f"response-surface box; {inside.size} predicted by the quadratic model (OLS) within "
                f"+-{tol:.4g} N of {ctx.target:g} N; the first {len(samples)} in draw order kept. "
                "predicted_sd_N is the standard error of the predicted mean (a new run scatters by "
                "residual_sd_N more); the factors not listed stay at the card's values"
            ),
        }
    )


def _mid(band: tuple[float, float, float]) -> tuple[float, float, float]:
    """(target, low, high) of a target's band (low, target, high)."""
    low, target, high = band
    return target, low, high


class Optimise(Stage):
    name = "optimise"
    Config = OptimiseStage

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        from workbench.calibration import optimize

        model = done["rsm"].objects["model"]
        models = done["rsm"].objects.get("models") or {}
        if models:  # several targets: Design-Expert's multi-response desirability
            goals = [optimize.Goal(t.name, *_mid(t.band()), weight=t.weight, importance=t.importance)
                     for t in ctx.targets]
            multi = optimize.desirability_multi(models, goals)
            values = {**ctx.centre(), **multi.real}
            data = {"optimum": multi.to_dict(), "values": values, "multi_response": True,
                    "solution_set": solution_set(ctx, model)}
            write_json(ctx.out / f"{self.name}.json", clean(data))
            return StageResult(clean(data), objects={"optimum": multi, "model": model, "multi": True})
        tol = ctx.target * ctx.tolerance_pct / 100.0
        opt = optimize.desirability_target(model, ctx.target, tolerance=tol)
        values = {**ctx.centre(), **opt.real}
        data = {"optimum": opt.to_dict(), "values": values, "solution_set": solution_set(ctx, model)}
        write_json(ctx.out / f"{self.name}.json", clean(data))
        return StageResult(clean(data), objects={"optimum": opt, "model": model})

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        if result.objects.get("multi"):
            opt = result.data["optimum"]
            table = pd.DataFrame(opt["responses"]).T
            text = (f"Overall desirability D = {opt['desirability']:.4g} (geometric mean of the individual "
                    "desirabilities, each to the power of its importance) at " + ", ".join(
                        f"{k} = {v:.5g}" for k, v in (opt["real"] or opt["coded"]).items()) + ".")
            return [report.Section("Multi-response optimisation (desirability)", text=text,
                                   tables={"optimise_responses": table})]
        sections = report.optimum_sections(result.objects["model"], result.objects["optimum"])
        sol = result.data["solution_set"]
        table = pd.DataFrame(
            [{**s["values"], "predicted_N": s["predicted_N"], "predicted_sd_N": s["predicted_sd_N"]}
             for s in sol["samples"]]
        )
        text = (
            f"{sol['sample_count']} of {sol['candidates']} candidate settings are predicted within "
            f"{sol['tolerance_pct']:g} % of {sol['target_N']:g} N; {len(sol['samples'])} of them are "
            "the card's solution set (impact studies draw cards from it: workbench impact "
            "--card-samples). " + sol["note"] + "."
        )
        sections.append(report.Section("Solution set", text=text, tables={"solution_set": table}))
        return sections
