"""Stage ``bayes``: Bayesian calibration on Gaussian-process emulators, one per target response.

The ``"bayes"`` route (``method = "bayes"``, ``workbench calibrate --method bayes``), after Kennedy and
O'Hagan (2001) without a model-discrepancy term unless the data call for one (below). Every factor is
varied over its whole range; every design point is simulated once per packing seed and each point's
simulation gives every target's response (``ResponsesSimulator``).

1. **Packing scatter**: ``scatter_runs`` runs at the box centre with seeds ``seed .. seed + n - 1``
   (checkpoint ``bayes_scatter``); per target the sample sd ``sigma_seed`` of one run.
2. **Start**: ``start_points`` runs of a Latin hypercube (``surrogate.start_design``; default
   2 x factors + 2), each with a packing of its own (checkpoint ``bayes_start``).
3. **Emulators**: one Gaussian process per target response (``surrogate.fit_gp``: constant x Matern
   5/2 with one length scale per factor + white noise), on every run of this stage but the check's.
4. **Posterior**: prior uniform over the plan's factor box (``priors`` puts a normal, truncated to the
   box, on a factor). Likelihood, per target, normal: measured mean ``y`` against the emulator mean
   ``mu(x)`` with variance ``se^2 + sigma_seed^2 + s^2(x) (+ delta^2)``: ``se`` the measurement's own
   standard error (replicates: sample sd / sqrt(n); a value: its ``standard_uncertainty``; a range
   [low, high]: a normal of the range's mid and sd (high - low) / sqrt(12), the sd of the uniform
   distribution over the range, as ``materials.card.Measurement.standard_error``), ``sigma_seed`` the
   packing scatter of one simulation, ``s^2(x)`` the emulator's predictive (latent) variance.
   Sampled with emcee's affine-invariant ensemble (``walkers`` x ``steps``, ``burn`` discarded),
   seeded, so a rerun gives the same chain.
5. **Sequential design**: while the posterior moves, ``batch_size`` (default: the worker count) new
   runs among the posterior samples where the emulators are least sure relative to the data
   (``sum_t s_t^2(x) / (se_t^2 + sigma_seed_t^2)``), kept ``min_distance`` apart (checkpoint
   ``bayes_batch_<i>``). **Stopping rule**: after a batch, the largest shift of any factor's posterior
   5 %, 50 % or 95 % quantile since the previous round, in fractions of the factor's range, is below
   ``stop_change``; or ``max_rounds``; or the budget ``max_simulations`` leaves no room for another
   batch beside the check.
6. **Discrepancy**: per target ``z = (y - mean mu) / sd`` of the final posterior predictive. The data
   call for a discrepancy when ``|z| > discrepancy_z`` (the model cannot reach the measurement within
   its uncertainty); with ``discrepancy = "auto"`` a constant-variance discrepancy ``delta^2 = (y -
   mean mu)^2 - (se^2 + sigma_seed^2)`` is then added for that target and the posterior sampled again;
   ``"none"`` only reports it.
7. **Posterior predictive check** by simulation: ``check_runs`` runs at posterior draws with fresh
   packings (seeds ``seed + 1000 + i``, checkpoint ``bayes_check``). Per target the checked 90 %
   interval of a measurement is ``mean +- 1.645 sqrt(var(runs) + se^2 + delta^2)`` (the runs' spread:
   posterior and packing; ``se``: the measurement's own error; ``delta``: the discrepancy, if any);
   ``inside`` when the measured mean (a range: its mid) lies in it. The calibration passes when every
   target is inside.

``predicted``: the emulators' posterior predictive of each measurement (mean, and the 5-95 %
quantiles of draws ``mu + N(0, s^2 + sigma_seed^2 + se^2 + delta^2)`` over the kept samples). The
card's values are the kept posterior sample of highest posterior density. Every choice is a function of the
checkpointed results (fixed seeds; emulators with fixed ``random_state``), so a killed calibration
resumes to the same posterior and card; resume with the same ``--workers`` (or set ``batch_size``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from workbench.calibration.files import clean, write_csv, write_json
from workbench.calibration.stages.base import (
    VERIFY_SEED_OFFSET,
    Context,
    Handovers,
    Stage,
    StageConfig,
    StageResult,
)
from workbench.calibration.stages.surrogate import GPModel, fit_gp, start_design

__all__ = ["Bayes", "BayesStage", "NormalPrior", "Z90"]

#: the normal quantile of a central 90 % interval
Z90 = 1.6448536269514722


class NormalPrior(BaseModel):
    """A normal prior on a factor (its SI unit), truncated to the factor's range."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    mean: float
    sd: float = Field(gt=0)


class BayesStage(StageConfig):
    """Settings of the Bayesian route (see the module docstring)."""

    scatter_runs: int = Field(default=4, ge=2, le=50, description="seeds at the centre: packing scatter")
    start_points: int | None = Field(default=None, ge=2, le=500, description="default 2 x factors + 2")
    batch_size: int | None = Field(default=None, ge=1, le=64, description="default: the worker count")
    max_simulations: int = Field(default=40, ge=4, le=2000, description="every run, the check's included")
    check_runs: int = Field(default=6, ge=2, le=200, description="runs at posterior draws")
    max_rounds: int = Field(default=10, ge=0, le=200)
    stop_change: float = Field(default=0.05, gt=0, lt=1,
                               description="stop when no posterior quantile moves more (fraction of range)")
    walkers: int = Field(default=32, ge=4, le=512)
    steps: int = Field(default=1500, ge=100, le=100000)
    burn: int = Field(default=500, ge=0)
    keep: int = Field(default=300, ge=10, le=5000, description="thinned posterior samples kept")
    kernel: Literal["matern52", "matern32", "rbf"] = "matern52"
    restarts: int = Field(default=3, ge=0, le=50)
    min_distance: float = Field(default=0.05, ge=0.0, lt=1.0)
    priors: dict[str, NormalPrior] = Field(default_factory=dict)
    discrepancy: Literal["none", "auto"] = "none"
    discrepancy_z: float = Field(default=3.0, gt=0)


def _quantiles(u: np.ndarray) -> np.ndarray:
    return np.quantile(u, [0.05, 0.5, 0.95], axis=0)


class Bayes(Stage):
    name = "bayes"
    Config = BayesStage
    routes = ("bayes",)

    @classmethod
    def check_plan(cls, plan) -> None:
        cfg, k = plan.stages.bayes, len(plan.factors)
        names = [f.name for f in plan.factors]
        for name in cfg.priors:
            if name not in names:
                raise ValueError(f"@stages.bayes.priors.{name}: not a factor of the plan "
                                 f"({', '.join(names)})")
        if cfg.burn >= cfg.steps:
            raise ValueError(f"@stages.bayes.burn: {cfg.burn} discards every one of the {cfg.steps} steps")
        if cfg.walkers < 2 * k:
            raise ValueError(f"@stages.bayes.walkers: emcee needs at least 2 x factors = {2 * k} walkers")
        start = cfg.start_points or 2 * k + 2
        need = cfg.scatter_runs + start + cfg.check_runs
        if need > cfg.max_simulations:
            raise ValueError(
                f"@stages.bayes.max_simulations: {cfg.max_simulations} cannot hold the {cfg.scatter_runs} "
                f"scatter runs, {start} start points and {cfg.check_runs} check runs; give at least {need}")
        for i, t in enumerate(plan.targets):  # data given in the plan (measurement = NAME: the runner checks)
            if t.value is not None and t.standard_uncertainty is None:
                raise ValueError(f"@targets[{i}].standard_uncertainty: --method bayes needs each target's "
                                 "uncertainty; a value needs its standard_uncertainty")
            if t.replicates is not None and len(t.replicates) < 2:
                raise ValueError(f"@targets[{i}].replicates: one replicate gives no uncertainty; "
                                 "--method bayes needs at least two")
            if t.range is not None and t.range[0] == t.range[1]:
                raise ValueError(f"@targets[{i}].range: a range of zero width gives no uncertainty")

    # ------------------------------------------------------------------------------------- run

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        cfg, plan, names = self.config(ctx.plan), ctx.plan, ctx.names
        k = len(names)
        targets = ctx.targets
        batch = cfg.batch_size or ctx.workers
        n_start = cfg.start_points or 2 * k + 2
        lo = np.array([f.low for f in plan.factors])
        hi = np.array([f.high for f in plan.factors])
        runs: list[dict[str, Any]] = []

        def real(u: np.ndarray) -> list[dict[str, float]]:
            return [dict(zip(names, (lo + row * (hi - lo)).tolist(), strict=True))
                    for row in np.atleast_2d(u)]

        def simulate(checkpoint: str, kind: str, rnd: int, units: np.ndarray, seeds: list[int]) -> None:
            results = ctx.simulate(checkpoint, real(units), [[s] for s in seeds])
            for u, values, s, res in zip(units, real(units), seeds, results, strict=True):
                runs.append({"kind": kind, "round": rnd, "u": np.asarray(u, float), "values": values,
                             "seed": s, "targets": res["targets"]})

        base = plan.seed
        simulate("bayes_scatter", "scatter", 0, np.full((cfg.scatter_runs, k), 0.5),
                 [base + i for i in range(cfg.scatter_runs)])
        scatter = {t.name: float(np.std([r["targets"][t.name] for r in runs], ddof=1)) for t in targets}
        start = start_design("latin_hypercube", n_start, k, plan.seed)
        simulate("bayes_start", "start", 0, start, [base + cfg.scatter_runs + j for j in range(n_start)])
        se = {t.name: float(t.standard_error) for t in targets}
        delta = {t.name: 0.0 for t in targets}

        rounds: list[dict] = []
        rnd = 0
        prev_q = None
        stop_reason = ""
        while True:
            models = self._fit(ctx, cfg, runs, scatter)
            post = self._sample(ctx, cfg, models, se, scatter, delta, rnd)
            q = _quantiles(post["u"])
            change = None if prev_q is None else float(np.max(np.abs(q - prev_q)))
            used = len(runs)
            rounds.append({"round": rnd, "simulations": used, "posterior_change": change,
                           "median": dict(zip(names, real(q[1])[0].values(), strict=True)),
                           "acceptance": post["acceptance"]})
            prev_q = q
            n_batch = min(batch, cfg.max_simulations - cfg.check_runs - used)
            if change is not None and change < cfg.stop_change:
                stop_reason = (f"the posterior moved {change:.3g} of a factor's range since the previous "
                               f"round, below stop_change = {cfg.stop_change:g}")
                break
            if rnd >= cfg.max_rounds:
                stop_reason = f"max_rounds = {cfg.max_rounds} reached"
                break
            if n_batch < 1:
                stop_reason = (f"the budget max_simulations = {cfg.max_simulations} leaves no room for "
                               f"another batch beside the {cfg.check_runs} check runs")
                break
            rnd += 1
            existing = np.array([r["u"] for r in runs])
            pick = self._choose(cfg, models, post["u"], existing, n_batch, se, scatter)
            j0 = sum(1 for r in runs if r["kind"] != "scatter")
            simulate(f"bayes_batch_{rnd}", "batch", rnd, post["u"][pick],
                     [base + cfg.scatter_runs + j0 + i for i in range(len(pick))])

        # discrepancy: does the final posterior reach each measurement within its uncertainty?
        pred = self._predictive(ctx, models, post["u"], se, scatter, delta, plan.seed)
        z = {t.name: (t.mean - pred[t.name]["mean"]) / pred[t.name]["sd"] for t in targets}
        called = [n for n, v in z.items() if abs(v) > cfg.discrepancy_z]
        mean_before = {n: p["mean"] for n, p in pred.items()}
        if called and cfg.discrepancy == "auto":
            for n in called:
                t = next(t for t in targets if t.name == n)
                delta[n] = math.sqrt(max((t.mean - pred[n]["mean"]) ** 2 - se[n] ** 2 - scatter[n] ** 2, 0.0))
            post = self._sample(ctx, cfg, models, se, scatter, delta, rnd + 1000)
            pred = self._predictive(ctx, models, post["u"], se, scatter, delta, plan.seed)
        discrepancy = {
            "mode": cfg.discrepancy, "threshold_z": cfg.discrepancy_z, "z": z, "called_for": called,
            "predictive_mean_before": mean_before,
            "used": bool(called and cfg.discrepancy == "auto"), "delta": delta,
            "statement": (
                "no discrepancy term: every measurement lies within "
                f"{cfg.discrepancy_z:g} predictive sd of the calibrated emulators" if not called else
                f"the data call for a discrepancy term on {', '.join(called)} (|z| > {cfg.discrepancy_z:g})"
                + ("; a constant-variance term was added" if cfg.discrepancy == "auto" else
                   "; none was added (stages.bayes.discrepancy = 'none')")),
        }

        # predictive check by simulation at posterior draws
        rng = np.random.default_rng([plan.seed, 99])
        draws = rng.choice(len(post["u"]), size=cfg.check_runs, replace=len(post["u"]) < cfg.check_runs)
        simulate("bayes_check", "check", rnd, post["u"][draws],
                 [base + VERIFY_SEED_OFFSET + i for i in range(cfg.check_runs)])
        checks = [r for r in runs if r["kind"] == "check"]
        summaries = []
        for t in targets:
            ys = np.array([r["targets"][t.name] for r in checks])
            mean, sd = float(ys.mean()), float(ys.std(ddof=1))
            half = Z90 * math.sqrt(sd**2 + se[t.name] ** 2 + delta[t.name] ** 2)
            interval = [mean - half, mean + half]
            inside = interval[0] <= t.mean <= interval[1]
            summaries.append({
                "name": t.name, "response": t.response, "surface": t.surface,
                "measurement_model": t.measurement_model, "measured": t.measured(),
                "predicted": {"mean": pred[t.name]["mean"], "interval_90": pred[t.name]["interval_90"],
                              "sd": pred[t.name]["sd"]},
                "checked": {"mean": mean, "interval_90": interval, "sd_runs": sd, "values": ys.tolist()},
                "packing_scatter_sd": scatter[t.name], "discrepancy_sd": delta[t.name],
                "inside": bool(inside), "passed": bool(inside),
            })
        best = int(np.argmax(post["logp"]))
        values = real(post["u"][best])[0]
        samples = real(post["u"])
        med = _quantiles(post["u"])
        posterior_summary = {
            n: {"median": float(lo[i] + med[1, i] * (hi[i] - lo[i])),
                "interval_90": [float(lo[i] + med[0, i] * (hi[i] - lo[i])),
                                float(lo[i] + med[2, i] * (hi[i] - lo[i]))],
                "low": float(lo[i]), "high": float(hi[i])}
            for i, n in enumerate(names)
        }
        passed = all(s["passed"] for s in summaries)
        table = [{"run": i + 1, "kind": r["kind"], "round": r["round"], **r["values"], "seed": r["seed"],
                  **{f"{n}": v for n, v in r["targets"].items()}} for i, r in enumerate(runs)]
        data: dict[str, Any] = {
            "design": {"kind": "latin_hypercube+gaussian_process_emulators+emcee", "scatter_runs":
                       cfg.scatter_runs, "start_points": n_start, "batch_size": batch, "kernel": cfg.kernel,
                       "max_simulations": cfg.max_simulations, "check_runs": cfg.check_runs,
                       "walkers": cfg.walkers, "steps": cfg.steps, "burn": cfg.burn,
                       "priors": {n: ({"kind": "normal", **cfg.priors[n].model_dump()} if n in cfg.priors
                                      else {"kind": "uniform"}) for n in names}},
            "runs": table,
            "rounds": rounds,
            "stopped": stop_reason,
            "packing_scatter_sd": scatter,
            "emulators": {n: m.to_dict() for n, m in models.items()},
            "likelihood": (
                "normal per target: measured mean vs emulator mean, variance se^2 + sigma_seed^2 + "
                "emulator variance (+ discrepancy); a range [low, high] as a normal of its mid and sd "
                "(high - low)/sqrt(12)"),
            "discrepancy": discrepancy,
            "posterior": {
                "samples": samples,
                "summary": posterior_summary,
                "sample_count": len(samples),
                "acceptance": post["acceptance"],
                "note": (f"emcee ensemble, {cfg.walkers} walkers x {cfg.steps} steps, {cfg.burn} burn-in, "
                         f"thinned to {len(samples)} samples"),
            },
            "targets": summaries,
            "values": values,
            "passed": passed,
            "simulations": len(runs),
            "ranges": [[f.low, f.high] for f in plan.factors],
        }
        if not passed:
            missed = [s["name"] for s in summaries if not s["inside"]]
            data["message"] = (f"the posterior predictive check missed {', '.join(missed)}: the measurement "
                               "lies outside the 90 % interval of the check's simulations")
        data = clean(data)
        write_csv(ctx.out / f"{self.name}.csv", table)
        write_json(ctx.out / f"{self.name}.json", data)
        return StageResult(data, objects={"models": models, "runs": runs})

    # ------------------------------------------------------------------------------------ parts

    def _fit(self, ctx: Context, cfg: BayesStage, runs: list[dict], scatter: dict) -> dict[str, GPModel]:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            return self._fit_all(ctx, cfg, runs, scatter)

    def _fit_all(self, ctx: Context, cfg: BayesStage, runs: list[dict], scatter: dict) -> dict[str, GPModel]:
        u = np.array([r["u"] for r in runs if r["kind"] != "check"])
        models = {}
        for t in ctx.targets:
            y = np.array([r["targets"][t.name] for r in runs if r["kind"] != "check"])
            models[t.name] = fit_gp(u, y, ctx.names, cfg.kernel, cfg.restarts, ctx.plan.seed,
                                    noise_floor=0.5 * scatter[t.name])
        return models

    def _log_posterior(self, ctx, cfg, models, se, scatter, delta):
        plan = ctx.plan
        lo = np.array([f.low for f in plan.factors])
        hi = np.array([f.high for f in plan.factors])
        priors = [(i, p) for i, f in enumerate(plan.factors) if (p := cfg.priors.get(f.name)) is not None]

        def logp(u: np.ndarray) -> np.ndarray:
            u = np.atleast_2d(u)
            out = np.zeros(len(u))
            inside = np.all((u >= 0.0) & (u <= 1.0), axis=1)
            out[~inside] = -np.inf
            if not inside.any():
                return out
            x = u[inside]
            ll = np.zeros(len(x))
            for t in ctx.targets:
                mu, s = models[t.name].predict(x)
                var = se[t.name] ** 2 + scatter[t.name] ** 2 + s**2 + delta[t.name] ** 2
                ll += -0.5 * (mu - t.mean) ** 2 / var - 0.5 * np.log(2.0 * math.pi * var)
            for i, p in priors:
                real = lo[i] + x[:, i] * (hi[i] - lo[i])
                ll += -0.5 * ((real - p.mean) / p.sd) ** 2
            out[inside] = ll
            return out

        return logp

    def _sample(self, ctx, cfg, models, se, scatter, delta, rnd: int) -> dict:
        import emcee
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):  # tiny matrices: BLAS threads only wait on each other (10 ms a call)
            return self._sample_chain(emcee, ctx, cfg, models, se, scatter, delta, rnd)

    def _sample_chain(self, emcee, ctx, cfg, models, se, scatter, delta, rnd: int) -> dict:
        k = len(ctx.names)
        logp = self._log_posterior(ctx, cfg, models, se, scatter, delta)
        rng = np.random.default_rng([ctx.plan.seed, rnd, 7])
        p0 = rng.uniform(0.0, 1.0, size=(cfg.walkers, k))
        sampler = emcee.EnsembleSampler(cfg.walkers, k, logp, vectorize=True)
        sampler.random_state = np.random.RandomState(
            int(rng.integers(0, 2**31 - 1))).get_state()  # emcee draws its moves from this
        sampler.run_mcmc(p0, cfg.steps, progress=False)
        chain = sampler.get_chain(discard=cfg.burn, flat=True)
        lp = sampler.get_log_prob(discard=cfg.burn, flat=True)
        idx = np.unique(np.round(np.linspace(0, len(chain) - 1, min(cfg.keep, len(chain)))).astype(int))
        return {"u": chain[idx], "logp": lp[idx], "acceptance": float(np.mean(sampler.acceptance_fraction))}

    def _choose(self, cfg, models, cand, existing, n, se, scatter) -> list[int]:
        """``n`` posterior samples where the emulators are least sure relative to the data noise."""
        score = np.zeros(len(cand))
        for name, m in models.items():
            _, s = m.predict(cand)
            score += s**2 / (se[name] ** 2 + scatter[name] ** 2)
        k = cand.shape[1]
        dmin = cfg.min_distance * math.sqrt(k)
        near = np.full(len(cand), np.inf)
        for x in existing:
            near = np.minimum(near, np.linalg.norm(cand - x, axis=1))
        taken: list[int] = []
        for _ in range(n):
            d = dmin
            allowed = near >= d
            allowed[taken] = False
            while not allowed.any() and d > 1e-9:
                d /= 2.0
                allowed = near >= d
                allowed[taken] = False
            if not allowed.any():
                allowed = np.ones(len(cand), bool)
                allowed[taken] = False
            idx = np.flatnonzero(allowed)
            j = int(idx[np.lexsort((idx, -score[idx]))[0]])
            taken.append(j)
            near = np.minimum(near, np.linalg.norm(cand - cand[j], axis=1))
        return taken

    def _predictive(self, ctx, models, u, se, scatter, delta, seed) -> dict[str, dict]:
        """Per target the emulators' posterior predictive of the measurement: mean, sd, 90 % interval."""
        out = {}
        for i, t in enumerate(ctx.targets):
            mu, s = models[t.name].predict(u)
            var = s**2 + scatter[t.name] ** 2 + se[t.name] ** 2 + delta[t.name] ** 2
            rng = np.random.default_rng([seed, 98, i])
            draws = (mu[:, None] + np.sqrt(var)[:, None] * rng.standard_normal((len(mu), 20))).ravel()
            out[t.name] = {"mean": float(mu.mean()), "sd": float(draws.std()),
                           "interval_90": [float(np.quantile(draws, 0.05)), float(np.quantile(draws, 0.95))]}
        return out

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        d = result.data
        rows = [{"target": s["name"], "measured": s["measured"]["value"],
                 "predicted_mean": s["predicted"]["mean"], "predicted_lo": s["predicted"]["interval_90"][0],
                 "predicted_hi": s["predicted"]["interval_90"][1], "checked_mean": s["checked"]["mean"],
                 "checked_lo": s["checked"]["interval_90"][0], "checked_hi": s["checked"]["interval_90"][1],
                 "inside": s["inside"]} for s in d["targets"]]
        post = pd.DataFrame({n: {"median": v["median"], "lo_5": v["interval_90"][0],
                                 "hi_95": v["interval_90"][1]}
                             for n, v in d["posterior"]["summary"].items()}).T
        text = (f"{d['simulations']} simulations ({len(d['rounds']) - 1} batches); stopped: {d['stopped']}. "
                f"{d['likelihood']}. {d['discrepancy']['statement']}. {d['posterior']['note']}.")
        return [report.Section("Bayesian calibration (Gaussian-process emulators, emcee)", text,
                               tables={"bayes_targets": pd.DataFrame(rows), "bayes_posterior": post,
                                       "bayes_runs": pd.DataFrame(d["runs"])})]
