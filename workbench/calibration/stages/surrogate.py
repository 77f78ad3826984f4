"""Stage ``surrogate``: a Gaussian process on a space-filling start; new points where the target is met.

The surrogate route (``method = "surrogate"``, after the bracket and, with ``screening = true``, the
Plackett-Burman screening). Every factor of the plan is varied over its whole range:

1. **Start**: ``start_points`` runs (default factors + 1) of a Latin hypercube (or Sobol) design over
   the factor box (scipy.stats.qmc, seeded by the plan's ``seed``); checkpoint ``surrogate_start``.
2. **Model**: a Gaussian process (scikit-learn ``GaussianProcessRegressor``, ``normalize_y``): a
   constant times a Matern 5/2 (or 3/2, or RBF) kernel with one length scale per factor (ARD), in
   units of the factor's range, plus a white-noise kernel for the packing scatter. It learns from
   every simulation of this stage, each with a packing of its own (seeds ``seed + replicates * (1 + j)
   + r`` for run ``j``; verification runs too). The earlier stages' runs are not used: they share the
   plan's packing seeds (common random numbers), and one packing's offset would bias the model (the
   canonical lattice of seed 0 gives a force some 4-5 % below turned ones).
3. **Verification** after the start and after each batch: at the predicted best point (highest
   probability that the mean of the ``[stages.verify]`` runs lands within tolerance, ties by the
   predicted |error|), the verification runs with packing seeds ``Context.verification_seeds``
   (checkpoint ``surrogate_verify_<i>``); they join the model's data. The stage ends when a
   verification's mean lands within tolerance, or when ``max_simulations`` (every simulation of the
   calibration, the bracket's and screening's too, verification runs included) leaves no room for
   another verification.
4. **Batches** after a missed verification: ``batch_size`` points (default: as many as the runner's
   workers; fewer where the budget leaves less room beside the next verification) where a run is
   most likely to land within the target's tolerance: the probability ``P(|F - target| <= tol)``
   under the model's predictive normal, maximised over a Sobol candidate set; diversity by a minimum
   distance (``min_distance``, a fraction of the unit box's diagonal) from the runs so far and from
   the batch's points chosen before; checkpoint ``surrogate_batch_<i>``. The rounds do not depend on
   the budget (it only ends them), so raising ``max_simulations`` after a miss and running the same
   command again goes on from the checkpoints.

Every point chosen is a function of the checkpointed results before it (fixed seeds, the model fitted
with a fixed ``random_state``, points picked from a discrete candidate set), so a killed calibration
resumes with the same points and ends with the same card. The batch size is part of that: resume
with the same ``--workers`` (or set ``batch_size``).

Hands on ``data["values"]`` (the final verification's point), ``data["solution_set"]`` (settings the
final model predicts within tolerance, the contract in docs/interfaces.md), the final verification as
the summary's ``verify`` entry (``more``), and the fitted model in ``objects["gp"]``.
"""

from __future__ import annotations

import inspect
import math
import warnings
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator
from scipy.stats import norm, qmc

from workbench.calibration.files import clean, write_csv, write_json
from workbench.calibration.stages.base import Context, Handovers, Stage, StageConfig, StageResult
from workbench.calibration.stages.verify import verification, verification_section

__all__ = ["GPModel", "Surrogate", "SurrogateStage", "fit_gp", "solution_set", "start_design"]

#: at most this many settings of the solution set are kept (thinned in draw order)
SOLUTION_SAMPLES = 50


class SurrogateStage(StageConfig):
    """Settings of the surrogate route (see the module docstring).

    ``start_points``: runs of the space-filling start (default: factors + 1, the fewest allowed);
    ``batch_size``: points per batch (default: the runner's worker count); ``max_simulations``: every
    simulation of the calibration, verification runs included; ``candidates``: Sobol candidates per
    choice (a power of two); ``min_distance``: the batch's diversity rule, a fraction of the unit
    box's diagonal; ``noise_floor_pct``: the least packing scatter of one run the model may assume
    (% of the target); ``screening``: run the Plackett-Burman screening first (reported beside the
    model's length scales; the model does not learn from it).
    """

    start_points: int | None = Field(default=None, ge=1, le=500)
    design: Literal["latin_hypercube", "sobol"] = "latin_hypercube"
    batch_size: int | None = Field(default=None, ge=1, le=64)
    max_simulations: int = Field(default=15, ge=2, le=900)
    kernel: Literal["matern52", "matern32", "rbf"] = "matern52"
    restarts: int = Field(default=5, ge=0, le=50, description="optimiser restarts of the kernel fit")
    noise_floor_pct: float = Field(default=0.25, ge=0.0, le=10.0,
                                   description="least packing scatter of one run, % of the target")
    candidates: int = Field(default=4096, ge=64, le=65536)
    min_distance: float = Field(default=0.1, ge=0.0, lt=1.0)
    screening: bool = False

    @field_validator("candidates")
    @classmethod
    def _power_of_two(cls, v: int) -> int:
        if v & (v - 1):
            raise ValueError(f"{v} is not a power of two (Sobol points come in powers of two), e.g. 4096")
        return v


def _qmc(cls, d: int, seed: list[int], **kw):
    """A scipy.stats.qmc engine seeded by ``seed`` (``rng=`` where scipy has it, else ``seed=``)."""
    gen = np.random.default_rng(seed)
    key = "rng" if "rng" in inspect.signature(cls).parameters else "seed"
    return cls(d=d, **{key: gen}, **kw)


def start_design(kind: str, n: int, k: int, seed: int) -> np.ndarray:
    """The space-filling start: ``n`` points in the unit box ``[0, 1)^k``, (n, k)."""
    if kind == "sobol":
        with warnings.catch_warnings():  # n need not be a power of two: the first n points
            warnings.simplefilter("ignore", UserWarning)
            return _qmc(qmc.Sobol, k, [seed, 1]).random(n)
    return _qmc(qmc.LatinHypercube, k, [seed, 1], optimization="random-cd").random(n)


def _candidates(k: int, n: int, seed: list[int]) -> np.ndarray:
    return _qmc(qmc.Sobol, k, seed).random_base2(int(math.log2(n)))


class GPModel:
    """A fitted Gaussian process of the response (N) over the unit box of the factors.

    ``predict(u) -> (mean N, latent sd N)``: the latent sd is the model's uncertainty of the packing-
    averaged force; ``noise_sd`` (N) the packing scatter of one run (the white-noise kernel).
    """

    def __init__(self, gp, names: list[str], y: np.ndarray):
        self.gp = gp
        self.names = names
        self.n_train = len(y)
        scale = float(np.std(y)) or 1.0  # normalize_y divides by the training std (1 when constant)
        white = gp.kernel_.k2
        self.noise_sd = math.sqrt(white.noise_level) * scale
        self.length_scales = {n: float(v) for n, v in
                              zip(names, np.atleast_1d(gp.kernel_.k1.k2.length_scale), strict=True)}

    def predict(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean, sd = self.gp.predict(np.atleast_2d(u), return_std=True)
        latent = np.sqrt(np.maximum(sd**2 - self.noise_sd**2, 0.0))
        return mean, latent

    def within(self, u: np.ndarray, target: float, tol: float, runs: int) -> tuple[np.ndarray, ...]:
        """Probability that the mean of ``runs`` runs at ``u`` lands within ``tol`` of ``target``;
        also the mean and latent sd."""
        mean, latent = self.predict(u)
        sd = np.sqrt(latent**2 + self.noise_sd**2 / runs)
        p = norm.cdf((target + tol - mean) / sd) - norm.cdf((target - tol - mean) / sd)
        return p, mean, latent

    def to_dict(self) -> dict[str, Any]:
        import sklearn

        return {
            "kind": "gaussian_process",
            "library": f"scikit-learn {sklearn.__version__}",
            "kernel": str(self.gp.kernel_),
            "length_scales": self.length_scales,
            "length_scale_units": "fraction of each factor's range",
            "noise_sd_N": self.noise_sd,
            "log_marginal_likelihood": float(self.gp.log_marginal_likelihood_value_),
            "training_runs": self.n_train,
            "normalize_y": True,
        }


def fit_gp(u: np.ndarray, y: np.ndarray, names: list[str], kernel: str = "matern52", restarts: int = 5,
           seed: int = 0, noise_floor: float = 0.0) -> GPModel:
    """Fit the Gaussian process to runs ``u`` (n, k) in the unit box and responses ``y`` (n,) N.

    ``noise_floor``: the least packing scatter (sd of one run, N) the white-noise kernel may take: with
    about as many runs as factors the likelihood can otherwise explain the scatter away (noise 0,
    an interpolating model that believes every run exactly)."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel

    k = u.shape[1]
    scales = dict(length_scale=np.full(k, 0.5), length_scale_bounds=(1e-2, 1e3))
    shape = RBF(**scales) if kernel == "rbf" else Matern(**scales, nu=2.5 if kernel == "matern52" else 1.5)
    scale = float(np.std(y)) or 1.0
    low = min(max((noise_floor / scale) ** 2, 1e-8), 0.5)
    kern = ConstantKernel(1.0, (1e-3, 1e3)) * shape + WhiteKernel(max(1e-2, 2.0 * low), (low, 1.0))
    gp = GaussianProcessRegressor(kern, normalize_y=True, n_restarts_optimizer=restarts, random_state=seed)
    with warnings.catch_warnings():  # a length scale at its bound: a factor without effect
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(u, y)
    return GPModel(gp, names, y)


def _pick(score: np.ndarray, error: np.ndarray, allowed: np.ndarray) -> int:
    """The allowed candidate of highest ``score``, ties by smallest ``error``, then the first."""
    idx = np.flatnonzero(allowed)
    order = np.lexsort((idx, error[idx], -score[idx]))
    return int(idx[order[0]])


def choose_batch(model: GPModel, cand: np.ndarray, existing: np.ndarray, n: int, target: float, tol: float,
                 runs: int, min_distance: float) -> list[int]:
    """Indices of ``n`` candidates where a run (mean of ``runs``) most likely lands within tolerance,
    each at least ``min_distance`` x the box diagonal from the runs so far and from the others."""
    p, mean, _ = model.within(cand, target, tol, runs)
    error = np.abs(mean - target)
    dmin = min_distance * math.sqrt(cand.shape[1])
    taken: list[int] = []
    near = np.full(len(cand), np.inf)
    for x in existing:
        near = np.minimum(near, np.linalg.norm(cand - x, axis=1))
    for _ in range(n):
        allowed = near >= dmin
        d = dmin
        while not allowed.any():  # the box is full at this spacing: halve it
            d /= 2.0
            allowed = near >= d
        j = _pick(p, error, allowed & ~np.isin(np.arange(len(cand)), taken))
        taken.append(j)
        near = np.minimum(near, np.linalg.norm(cand - cand[j], axis=1))
    return taken


def solution_set(ctx: Context, model: GPModel, seed: int) -> dict[str, Any]:
    """The settings the model predicts within tolerance (contract in docs/interfaces.md)."""
    names = ctx.names
    tol = ctx.target * ctx.tolerance_pct / 100.0
    cand = _candidates(len(names), 4096, [seed, 2])
    mean, latent = model.predict(cand)
    inside = np.flatnonzero(np.abs(mean - ctx.target) <= tol)
    keep = inside
    if len(inside) > SOLUTION_SAMPLES:
        keep = inside[np.unique(np.round(np.linspace(0, len(inside) - 1, SOLUTION_SAMPLES)).astype(int))]
    real = _to_real(ctx, cand[keep])
    return clean({
        "model": "gaussian_process",
        "factors": names,
        "paths": {f.name: f.paths for f in ctx.plan.factors},
        "target_N": ctx.target,
        "tolerance_pct": ctx.tolerance_pct,
        "measurement_model": ctx.measurement_model,
        "samples": [
            {"values": row, "predicted_N": float(mean[j]), "predicted_sd_N": float(latent[j])}
            for row, j in zip(real, keep, strict=True)
        ],
        "sample_count": int(len(inside)),
        "candidates": len(cand),
        "note": (
            f"{len(inside)} of {len(cand)} scrambled Sobol points over the factor box (seed "
            f"[{seed}, 2]) have a Gaussian-process mean within {ctx.tolerance_pct:g} % of "
            f"{ctx.target:g} N; up to {SOLUTION_SAMPLES} of them, evenly in draw order. predicted_sd_N is "
            "the model's uncertainty of the packing-averaged force (seed_spread gives the packing scatter)"
        ),
    })


def _to_real(ctx: Context, u: np.ndarray) -> list[dict[str, float]]:
    lo = np.array([f.low for f in ctx.plan.factors])
    hi = np.array([f.high for f in ctx.plan.factors])
    return [dict(zip(ctx.names, (lo + row * (hi - lo)).tolist(), strict=True)) for row in np.atleast_2d(u)]


def _to_unit(ctx: Context, values: dict[str, float]) -> np.ndarray:
    return np.array([(values[f.name] - f.low) / (f.high - f.low) for f in ctx.plan.factors])


def earlier_simulations(done: Handovers) -> int:
    """Simulations of the stages that ran before (each run row's seeds)."""
    return sum(len(str(r["seeds"]).split()) for d in done.values() for r in d.data.get("runs", []))


class Surrogate(Stage):
    name = "surrogate"
    Config = SurrogateStage
    routes = ("surrogate",)

    @classmethod
    def check_plan(cls, plan) -> None:
        from workbench.calibration import designs

        k, cfg = len(plan.factors), plan.stages.surrogate
        if cfg.start_points is not None and cfg.start_points < k + 1:
            raise ValueError(
                f"@stages.surrogate.start_points: {cfg.start_points} start points for {k} factors; the "
                f"Gaussian process needs at least factors + 1 = {k + 1}"
            )
        reps = plan.replicates
        earlier = 2 * reps if plan.stages.bracket.enabled else 0
        if cfg.screening:
            sc = plan.stages.screening
            runs = (len(sc.matrix) + sc.center_points if sc.design == "supplied"
                    else len(designs.plackett_burman(k, center_points=sc.center_points)))
            earlier += runs * reps
        start = cfg.start_points or k + 1
        need = earlier + start * reps + plan.stages.verify.runs
        if need > cfg.max_simulations:
            raise ValueError(
                f"@stages.surrogate.max_simulations: {cfg.max_simulations} simulations cannot hold the "
                f"{earlier} of the bracket/screening, {start * reps} of the start and "
                f"{plan.stages.verify.runs} of one verification; give at least {need}"
            )

    def run(self, ctx: Context, done: Handovers) -> StageResult:
        cfg, plan, names = self.config(ctx.plan), ctx.plan, ctx.names
        k, reps = len(names), plan.replicates
        batch = cfg.batch_size or ctx.workers
        n_start = cfg.start_points or k + 1
        n_verify = plan.stages.verify.runs
        tol = ctx.target * ctx.tolerance_pct / 100.0
        used = earlier_simulations(done)
        budget = cfg.max_simulations
        design = {
            "kind": cfg.design, "start_points": n_start, "batch_size": batch, "kernel": cfg.kernel,
            "candidates": cfg.candidates, "min_distance": cfg.min_distance, "max_simulations": budget,
            "earlier_simulations": used,
        }
        if used + n_start * reps + n_verify > budget:
            msg = (f"the {used} simulations of the earlier stages leave no room in "
                   f"stages.surrogate.max_simulations = {budget} for the start ({n_start * reps}) and one "
                   f"verification ({n_verify}); raise it to at least {used + n_start * reps + n_verify}")
            data = {"design": design, "runs": [], "passed": False, "message": msg}
            return StageResult(clean(data), stop=msg)

        runs: list[dict[str, Any]] = []  # one per row: kind, round, unit point, values, result, prediction
        train_u: list[np.ndarray] = []
        train_y: list[float] = []

        def simulate(checkpoint: str, kind: str, rnd: int, units: np.ndarray, pred=None) -> None:
            rows = _to_real(ctx, units)
            j0 = sum(1 for r in runs if r["kind"] != "verification")
            seeds = [[plan.seed + reps * (1 + j0 + i) + r for r in range(reps)] for i in range(len(rows))]
            results = ctx.simulate(checkpoint, rows, seeds)
            for i, (u, values, res) in enumerate(zip(units, rows, results, strict=True)):
                runs.append({"kind": kind, "round": rnd, "u": u, "values": values, "result": res,
                             "predicted": None if pred is None else (pred[0][i], pred[1][i])})
                train_u.extend([u] * len(res["responses"]))
                train_y.extend(res["responses"])

        def fit() -> GPModel:
            return fit_gp(np.array(train_u), np.array(train_y), names, cfg.kernel, cfg.restarts, plan.seed,
                          noise_floor=cfg.noise_floor_pct / 100.0 * ctx.target)

        simulate("surrogate_start", "start", 0, start_design(cfg.design, n_start, k, plan.seed))
        used += n_start * reps
        verifications: list[dict] = []
        rounds: list[dict] = []
        rnd = 0
        model = fit()
        while budget - used >= n_verify:
            rnd += 1
            # round 1 verifies the start's best point; each later round first runs a batch, then verifies
            n_batch = 0 if rnd == 1 else min(batch, (budget - used - n_verify) // reps)
            info: dict[str, Any] = {"round": rnd, "batch": [], "model_before": model.to_dict()}
            if n_batch >= 1:
                cand = _candidates(k, cfg.candidates, [plan.seed, rnd, 0])
                existing = np.array([r["u"] for r in runs])
                pick = choose_batch(model, cand, existing, n_batch, ctx.target, tol, reps, cfg.min_distance)
                p, mean, latent = model.within(cand[pick], ctx.target, tol, reps)
                simulate(f"surrogate_batch_{rnd - 1}", "batch", rnd, cand[pick], (mean, latent))
                used += n_batch * reps
                info["batch"] = [{"values": r["values"], "probability_within": float(pi)}
                                 for r, pi in zip(runs[-n_batch:], p, strict=True)]
                model = fit()
            # the verification point: among fresh candidates and the runs so far
            cand = np.vstack([_candidates(k, cfg.candidates, [plan.seed, rnd, 1]),
                              np.array([r["u"] for r in runs])])
            p, mean, latent = model.within(cand, ctx.target, tol, n_verify)
            j = _pick(p, np.abs(mean - ctx.target), np.ones(len(cand), bool))
            values = _to_real(ctx, cand[j])[0]
            ver = verification(ctx, values, f"surrogate_verify_{rnd}")
            used += n_verify
            ver["predicted_N"] = float(mean[j])
            ver["predicted_sd_N"] = float(latent[j])
            ver["probability_within"] = float(p[j])
            verifications.append(ver)
            info["verification"] = {k_: ver[k_] for k_ in ("values", "mean_N", "mean_relative_error_pct",
                                                            "passed", "predicted_N", "probability_within")}
            rounds.append(info)
            for t in ver["runs"]:
                runs.append({"kind": "verification", "round": rnd, "u": cand[j], "values": values,
                             "result": {"response": t["response_N"], "responses": [t["response_N"]],
                                        "seeds": [t["seed"]]},
                             "predicted": (mean[j], latent[j])})
                train_u.append(cand[j])
                train_y.append(t["response_N"])
            model = fit()
            if ver["passed"]:
                break
        final = verifications[-1]
        table = self._table(ctx, runs, model)
        data: dict[str, Any] = {
            "design": design,
            "runs": table,
            "rounds": rounds,
            "model": model.to_dict(),
            "length_scales": model.length_scales,
            "ranges": [[f.low, f.high] for f in plan.factors],
            "verifications": [{k_: v for k_, v in ver.items()} for ver in verifications],
            "values": final["values"],
            "passed": final["passed"],
            "simulations": used - design["earlier_simulations"],
            "simulations_in_all": used,
            "solution_set": solution_set(ctx, model, plan.seed),
        }
        if "screening" in done:
            data["screening_effects"] = done["screening"].data["analysis"]["effects"]
        if not final["passed"]:
            data["message"] = (
                f"the budget stages.surrogate.max_simulations = {budget} leaves no room for another "
                f"verification after {len(verifications)} (the last at "
                f"{final['mean_relative_error_pct']:+.2f} % "
                f"of {ctx.target:g} N, beyond the {ctx.tolerance_pct:g} % tolerance); raise it and run the "
                "same command again to go on from the checkpoints"
            )
        data = clean(data)
        write_csv(ctx.out / f"{self.name}.csv", table)
        write_json(ctx.out / f"{self.name}.json", data)
        return StageResult(data, objects={"gp": model, "runs": runs}, more={"verify": final})

    def _table(self, ctx: Context, runs: list[dict], model: GPModel) -> list[dict]:
        """One row per run (verification runs one per packing), with the prediction the point was chosen
        with (none for the start) and the final model's fit."""
        fitted, _ = model.predict(np.array([r["u"] for r in runs]))
        table = []
        for i, (r, fit) in enumerate(zip(runs, fitted, strict=True)):
            res = r["result"]
            row: dict[str, Any] = {"run": i + 1, "kind": r["kind"], "round": r["round"]}
            row.update({n: float(r["values"][n]) for n in ctx.names})
            row["seeds"] = " ".join(str(s) for s in res["seeds"])
            row["response_N"] = res["response"]
            row["relative_error_pct"] = ctx.error_pct(res["response"])
            pred = r["predicted"]
            row["predicted_N"] = None if pred is None else float(pred[0])
            row["predicted_sd_N"] = None if pred is None else float(pred[1])
            row["fitted_N"] = float(fit)
            table.append(row)
        return table

    def sections(self, result: StageResult) -> list:
        import pandas as pd

        from workbench.calibration import report

        d = result.data
        if "model" not in d:
            return [report.Section("Surrogate (Gaussian process)", d.get("message", ""))]
        model: GPModel = result.objects["gp"]
        scales = pd.DataFrame({"length_scale": d["length_scales"]})
        scales["relevance"] = scales["length_scale"].min() / scales["length_scale"]
        if "screening_effects" in d:
            eff = pd.DataFrame(d["screening_effects"]).T
            for col in ("effect", "contribution_pct", "p"):
                if col in eff:
                    scales[f"plackett_burman_{col}"] = pd.to_numeric(eff[col], errors="coerce")
        rounds = "; ".join(
            f"round {r['round']}: {len(r['batch'])} batch points, verification "
            f"{v['mean_relative_error_pct']:+.3f} % ({'within' if v['passed'] else 'outside'} tolerance, "
            f"predicted {v['predicted_N']:.4g} N, P(within) {v['probability_within']:.2f})"
            for r in d["rounds"] for v in [r["verification"]]
        )
        text = "\n\n".join([
            f"{d['design']['start_points']} {d['design']['kind']} start points, batches of "
            f"{d['design']['batch_size']}, {d['simulations']} simulations of this stage "
            f"({d['simulations_in_all']} in all, budget {d['design']['max_simulations']}). {rounds}.",
            f"Model: {d['model']['kernel']}; packing scatter (white noise) {d['model']['noise_sd_N']:.3g} N. "
            "Length scales in fractions of each factor's range: the shorter, the more the factor matters"
            + (" (beside the Plackett-Burman effects)." if "screening_effects" in d else "."),
            f"Solution set: {d['solution_set']['note']}.",
            *([d["message"]] if "message" in d else []),
        ])
        sections = [report.Section(
            "Surrogate (Gaussian process)", text,
            tables={"surrogate_length_scales": scales, "surrogate_runs": pd.DataFrame(d["runs"])},
            figures={"surrogate_predicted_vs_actual": _predicted_figure(d["runs"]),
                     "surrogate_design": _design_figure(result, model)},
        )]
        for i, ver in enumerate(d["verifications"], start=1):
            sections.append(verification_section(ver, f"surrogate_verify_{i}", f"Verification {i}"))
        return sections


_COLOURS = {"start": "tab:blue", "batch": "tab:orange", "verification": "tab:green"}


def _predicted_figure(table: list[dict]):
    """Predicted vs actual: each chosen point's prediction when chosen (with its sd), and the final
    model's fit of every run."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 5))
    ax = fig.add_subplot()
    y = np.array([r["response_N"] for r in table])
    ax.scatter(y, [r["fitted_N"] for r in table], s=14, c="0.6", label="final model (fit)")
    for kind in ("batch", "verification"):
        rows = [r for r in table if r["kind"] == kind and r["predicted_N"] is not None]
        if rows:
            ax.errorbar([r["response_N"] for r in rows], [r["predicted_N"] for r in rows],
                        yerr=[r["predicted_sd_N"] for r in rows], fmt="o", color=_COLOURS[kind],
                        label=f"{kind}: predicted when chosen")
    lo, hi = float(y.min()), float(y.max())
    pad = 0.05 * (hi - lo or 1.0)
    ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=0.8)
    ax.set_xlabel("simulated force, N")
    ax.set_ylabel("predicted force, N")
    ax.set_title("Surrogate: predicted vs actual")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _design_figure(result: StageResult, model: GPModel):
    """The final design: every run over every factor (parallel coordinates, unit range), and the model's
    mean over the two most relevant factors (the others at the final point) with the tolerance band."""
    from matplotlib.figure import Figure

    d = result.data
    runs = result.objects["runs"]
    names = list(d["length_scales"])
    fig = Figure(figsize=(11, 4.6))
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1]})
    for r in runs:
        ax1.plot(range(len(names)), r["u"], "-o", ms=3, lw=0.8, alpha=0.7, color=_COLOURS[r["kind"]])
    for kind, colour in _COLOURS.items():
        ax1.plot([], [], "-o", color=colour, label=kind)
    ax1.set_xticks(range(len(names)), names)
    ax1.set_ylabel("position in the factor's range (0 = low, 1 = high)")
    ax1.set_title("Every run of the surrogate")
    ax1.legend(fontsize=8)
    order = sorted(names, key=lambda n: d["length_scales"][n])[:2]
    final_u = np.array([(d["values"][n] - lo) / (hi - lo) for n, (lo, hi) in zip(names, d["ranges"],
                                                                                  strict=True)])
    if len(names) >= 2:
        a, b = (names.index(n) for n in order)
        g = np.linspace(0.0, 1.0, 41)
        ga, gb = np.meshgrid(g, g)
        grid = np.tile(final_u, (ga.size, 1))
        grid[:, a], grid[:, b] = ga.ravel(), gb.ravel()
        mean, _ = model.predict(grid)
        target = d["solution_set"]["target_N"]
        tol = target * d["solution_set"]["tolerance_pct"] / 100.0
        cs = ax2.contourf(ga, gb, mean.reshape(ga.shape), levels=14, cmap="viridis")
        fig.colorbar(cs, ax=ax2, label="predicted force, N")
        ax2.contourf(ga, gb, np.abs(mean.reshape(ga.shape) - target), levels=[0.0, tol], colors="white",
                     alpha=0.45)
        edges = [v for v in (target - tol, target + tol) if mean.min() < v < mean.max()]
        if edges:
            ax2.contour(ga, gb, mean.reshape(ga.shape), levels=edges, colors="white", linewidths=1.0)
        for r in runs:
            ax2.plot(r["u"][a], r["u"][b], "o", ms=5, mec="k", color=_COLOURS[r["kind"]])
        ax2.plot(final_u[a], final_u[b], "*", ms=14, mec="k", color="red")
        ax2.set_xlabel(f"{order[0]} (fraction of range)")
        ax2.set_ylabel(f"{order[1]} (fraction of range)")
        ax2.set_title("Model mean, others at the final point\n(white: within tolerance; star: verified)",
                      fontsize=9)
    fig.tight_layout()
    return fig
