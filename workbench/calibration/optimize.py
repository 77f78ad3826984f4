"""Optimisation of a fitted response surface to a target value, by desirability, with its non-uniqueness.

Public API (stable):

``desirability_target(model, target, bounds_coded=None, tolerance=None, alpha=None) -> Optimum``

- ``model``: an ``analysis.RSMResult``. ``target``: the wanted response (response units).
- ``bounds_coded``: (k, 2) coded (low, high) per factor, default the design cube [-1, 1]^k.
- ``tolerance``: half-width of the acceptable band (response units), default 1 % of |target|. The
  Derringer-Suich "target is best" desirability (weights 1) is
  d = (y - L) / (T - L) for L <= y <= T, (U - y) / (U - T) for T <= y <= U, 0 outside, with
  L = T - tolerance and U = T + tolerance.

A one-response target is hit on a whole level set of the surface, so "the" optimum is not unique.
The search is deterministic: local minimisations of (yhat - T)^2 from a fixed lattice of starts
(3^k points for k <= 4, a fixed Sobol sequence otherwise) find the best reachable desirability; when
the target is reachable (d = 1), the chosen point is, among the points with yhat = T, the one with the
smallest prediction variance (the narrowest prediction interval), found by constrained minimisation
(SLSQP) from every start that reached the target. ``Optimum.solutions`` shows how non-unique the
answer is: every point of a regular grid over the bounds (21^k for k <= 3, fewer per axis above)
whose prediction lies within the tolerance, with the fraction of the box they cover and their extent
per factor (coded and, when the model has ranges, real). ``solutions_figure(model, optimum)`` draws
contour maps through the optimum with the target's contour and the tolerance band.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure
from scipy import optimize, stats
from scipy.stats import qmc

from workbench.calibration.analysis import RSMResult, _json, real_point

#: at most this many grid points of the solutions set are listed in ``solutions.points``
MAX_LISTED_SOLUTIONS = 200


def desirability(y, target: float, tolerance: float) -> np.ndarray:
    """Derringer-Suich two-sided "target is best" desirability (weights 1), in [0, 1], shape of y."""
    y = np.asarray(y, dtype=float)
    return np.clip(1.0 - np.abs(y - target) / tolerance, 0.0, 1.0)


@dataclass
class Solutions:
    """Grid points within the tolerance of the target: how non-unique the optimum is."""

    grid_points: int
    count: int
    fraction: float
    extent_coded: dict[str, list[float]]
    extent_real: dict[str, list[float]] | None
    points: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return _json(self.__dict__)


@dataclass
class Optimum:
    """The chosen point (coded and real), its prediction and intervals, and the solutions set."""

    target: float
    tolerance: float
    reachable: bool
    coded: dict[str, float]
    real: dict[str, float] | None
    predicted: float
    desirability: float
    std_error: float
    prediction_interval: list[float]
    confidence_interval: list[float]
    alpha: float
    solutions: Solutions
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "solutions"}
        d["solutions"] = self.solutions.to_dict()
        return _json(d)


def _bounds(model: RSMResult, bounds_coded) -> np.ndarray:
    k = len(model.names)
    if bounds_coded is None:
        return np.tile([-1.0, 1.0], (k, 1))
    b = np.asarray(bounds_coded, dtype=float)
    if b.shape != (k, 2) or not np.all(np.isfinite(b)):
        raise ValueError(f"bounds_coded must be {k} finite (low, high) pairs, one per factor {model.names}")
    for name, (lo, hi) in zip(model.names, b, strict=True):
        if not lo < hi:
            raise ValueError(f"bounds_coded of {name}: low {lo:g} must be below high {hi:g}")
    return b


def _starts(bounds: np.ndarray) -> np.ndarray:
    k = len(bounds)
    if k <= 4:
        unit = np.array(list(itertools.product([0.0, 0.5, 1.0], repeat=k)))
    else:
        unit = qmc.Sobol(k, scramble=True, seed=0).random(64)
    return bounds[:, 0] + unit * (bounds[:, 1] - bounds[:, 0])


def _grid(bounds: np.ndarray) -> np.ndarray:
    k = len(bounds)
    per_axis = {1: 201, 2: 51, 3: 21, 4: 11, 5: 7}.get(k, 5)
    axes = [np.linspace(lo, hi, per_axis) for lo, hi in bounds]
    if per_axis**k > 200_000:
        unit = qmc.Sobol(k, scramble=True, seed=0).random(2**16)
        return bounds[:, 0] + unit * (bounds[:, 1] - bounds[:, 0])
    return np.array(list(itertools.product(*axes)))


def desirability_target(
    model: RSMResult,
    target: float,
    bounds_coded=None,
    tolerance: float | None = None,
    alpha: float | None = None,
) -> Optimum:
    """Settings that bring the model's prediction to ``target`` (see the module docstring)."""
    if not np.isfinite(target):
        raise ValueError(f"target must be a finite number, got {target!r}")
    tolerance = 0.01 * abs(target) if tolerance is None else float(tolerance)
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive number (response units), got {tolerance!r}")
    alpha = model.alpha if alpha is None else alpha
    bounds = _bounds(model, bounds_coded)
    scale = max(abs(target), tolerance)

    beta = model.coefficients.to_numpy()

    def yhat(x):
        return float(model.model_matrix(x)[0] @ beta)

    def miss(x):
        return ((yhat(x) - target) / scale) ** 2

    local = []
    for x0 in _starts(bounds):
        res = optimize.minimize(miss, x0, method="L-BFGS-B", bounds=bounds, options={"ftol": 1e-15})
        local.append(np.clip(res.x, bounds[:, 0], bounds[:, 1]))
    local = np.array(local)
    misses = np.abs(model.predict(local, interval=None)["predicted"].to_numpy() - target)
    hit_tol = 1e-6 * scale
    notes: list[str] = []
    if misses.min() <= hit_tol:
        constraint = {"type": "eq", "fun": lambda x: (yhat(x) - target) / scale}
        best, best_var = None, np.inf
        for x0 in local[misses <= hit_tol]:
            res = optimize.minimize(
                lambda x: float(model.prediction_variance(x)[0]),
                x0,
                method="SLSQP",
                bounds=bounds,
                constraints=[constraint],
                options={"ftol": 1e-12, "maxiter": 500},
            )
            x = np.clip(res.x, bounds[:, 0], bounds[:, 1])
            if abs(yhat(x) - target) > hit_tol:
                x = x0
            var = float(model.prediction_variance(x)[0])
            if var < best_var - 1e-12:
                best, best_var = x, var
        point = best
        reachable = True
    else:
        point = local[int(np.argmin(misses))]
        reachable = bool(misses.min() <= tolerance)
        notes.append(
            f"the target is not reached inside the bounds: the closest prediction misses it by "
            f"{misses.min():.4g}"
        )

    pred = model.predict(point[None, :], interval="prediction", alpha=alpha).iloc[0]
    conf = model.predict(point[None, :], interval="confidence", alpha=alpha).iloc[0]
    names = model.names

    grid = _grid(bounds)
    gpred = model.predict(grid, interval=None)["predicted"].to_numpy()
    inside = np.abs(gpred - target) <= tolerance
    sol_pts = grid[inside]
    extent_coded = {
        n: [float(sol_pts[:, j].min()), float(sol_pts[:, j].max())] if len(sol_pts) else []
        for j, n in enumerate(names)
    }
    extent_real = None
    if model.ranges and len(sol_pts):
        lo = real_point(model, sol_pts.min(axis=0))
        hi = real_point(model, sol_pts.max(axis=0))
        extent_real = {n: [lo[n], hi[n]] for n in names}
    listed_idx = np.flatnonzero(inside)
    if listed_idx.size > MAX_LISTED_SOLUTIONS:
        listed_idx = listed_idx[np.linspace(0, listed_idx.size - 1, MAX_LISTED_SOLUTIONS).round().astype(int)]
    listed = []
    for i in listed_idx:
        entry = {"coded": dict(zip(names, grid[i].tolist(), strict=True)), "predicted": float(gpred[i])}
        if model.ranges:
            entry["real"] = real_point(model, grid[i])
        listed.append(entry)
    solutions = Solutions(
        grid_points=len(grid),
        count=int(inside.sum()),
        fraction=float(inside.mean()),
        extent_coded=extent_coded,
        extent_real=extent_real,
        points=listed,
    )
    if model._df_resid <= 0:
        notes.append("saturated model: no prediction interval")
    else:
        notes.append(
            f"{100 * (1 - alpha):g} % prediction interval for one new run at the optimum, "
            f"t({model._df_resid}) = {stats.t.ppf(1 - alpha / 2, model._df_resid):.4g}"
        )
    return Optimum(
        target=float(target),
        tolerance=tolerance,
        reachable=reachable,
        coded=dict(zip(names, point.tolist(), strict=True)),
        real=real_point(model, point),
        predicted=float(pred["predicted"]),
        desirability=float(desirability(pred["predicted"], target, tolerance)),
        std_error=float(pred["std_error"]),
        prediction_interval=[float(pred["lower"]), float(pred["upper"])],
        confidence_interval=[float(conf["lower"]), float(conf["upper"])],
        alpha=float(alpha),
        solutions=solutions,
        notes=notes,
    )


def solutions_figure(model: RSMResult, optimum: Optimum, points: int = 81) -> Figure:
    """Contour maps through the optimum (the other factors at their optimum values), one panel per
    factor pair, with the target's contour (solid red), the tolerance band (dashed) and the chosen
    point: the curve of equally good settings the optimum was picked from."""
    names = model.names
    pairs = list(itertools.combinations(range(len(names)), 2)) or [(0, 0)]
    fig = Figure(figsize=(4.6 * len(pairs), 4.2), layout="constrained")
    x0 = np.array([optimum.coded[n] for n in names])
    grid = np.linspace(-1.0, 1.0, points)
    for panel, (i, j) in enumerate(pairs, start=1):
        ax = fig.add_subplot(1, len(pairs), panel)
        if i == j:  # one factor: the response curve with the band
            x = np.tile(x0, (points, 1))
            x[:, 0] = grid
            ax.plot(grid, model.model_matrix(x) @ model.coefficients.to_numpy(), color="tab:blue")
            ax.axhline(optimum.target, color="r")
            for level in (optimum.target - optimum.tolerance, optimum.target + optimum.tolerance):
                ax.axhline(level, color="r", ls="--", lw=0.8)
            ax.plot([x0[0]], [optimum.predicted], "k*", ms=12)
            ax.set_xlabel(f"{names[0]} (coded)")
            ax.set_ylabel(model.response)
            continue
        gi, gj = np.meshgrid(grid, grid, indexing="ij")
        x = np.tile(x0, (gi.size, 1))
        x[:, i], x[:, j] = gi.ravel(), gj.ravel()
        z = (model.model_matrix(x) @ model.coefficients.to_numpy()).reshape(gi.shape)
        cs = ax.contourf(gi, gj, z, levels=15, cmap="viridis")
        fig.colorbar(cs, ax=ax, label=model.response)
        band = [optimum.target - optimum.tolerance, optimum.target + optimum.tolerance]
        if z.min() <= optimum.target <= z.max():
            ax.contour(gi, gj, z, levels=[optimum.target], colors="r", linewidths=1.8)
        if z.min() <= band[1] and z.max() >= band[0]:
            ax.contour(gi, gj, z, levels=band, colors="r", linestyles="--", linewidths=0.8)
        ax.plot([x0[i]], [x0[j]], "w*", ms=14, mec="k")
        ax.set_xlabel(f"{names[i]} (coded)")
        ax.set_ylabel(f"{names[j]} (coded)")
        others = [n for m, n in enumerate(names) if m not in (i, j)]
        if others:
            ax.set_title(", ".join(f"{n} = {optimum.coded[n]:.3g}" for n in others), fontsize=9)
    fig.suptitle(
        f"Settings predicting {optimum.target:g} +- {optimum.tolerance:g} (red), chosen point (star)"
    )
    return fig


# --- several responses: Design-Expert's multi-response desirability ------------------------------------


@dataclass(frozen=True)
class Goal:
    """A "target" goal of one response (Design-Expert): best at ``target``, acceptable in [low, high].

    ``weight`` (0.1-10) shapes both sides of the individual desirability, ``importance`` (1-5) is its
    exponent in the overall (geometric-mean) desirability."""

    name: str
    target: float
    low: float
    high: float
    weight: float = 1.0
    importance: int = 3

    def __post_init__(self):
        if not self.low <= self.target <= self.high or not self.low < self.high:
            raise ValueError(f"goal {self.name}: need low <= target <= high and low < high, got "
                             f"{self.low:g}, {self.target:g}, {self.high:g}")
        if not 0.1 <= self.weight <= 10.0 or self.importance not in (1, 2, 3, 4, 5):
            raise ValueError(f"goal {self.name}: weight within 0.1..10 and importance 1..5")


def goal_desirability(y, goal: Goal) -> np.ndarray:
    """Design-Expert's target-goal desirability, shape of ``y``: ((y - L) / (T - L))^w for L <= y <= T,
    ((U - y) / (U - T))^w for T <= y <= U, 0 outside [L, U]."""
    y = np.asarray(y, dtype=float)
    d = np.zeros_like(y)
    below = (y >= goal.low) & (y <= goal.target)
    above = (y > goal.target) & (y <= goal.high)
    d[below] = (((y[below] - goal.low) / (goal.target - goal.low)) ** goal.weight
                if goal.target > goal.low else 1.0)
    d[above] = (((goal.high - y[above]) / (goal.high - goal.target)) ** goal.weight
                if goal.high > goal.target else 1.0)
    return d


def overall_desirability(ds, importances) -> np.ndarray:
    """D = (prod d_i^r_i)^(1 / sum r_i): ``ds`` (n_responses, ...) individual desirabilities, ``importances``
    r_i (1-5). Zero where any d_i is zero."""
    ds = np.asarray(ds, dtype=float)
    r = np.asarray(importances, dtype=float).reshape((-1,) + (1,) * (ds.ndim - 1))
    with np.errstate(divide="ignore"):
        logs = np.where(ds > 0, np.log(np.where(ds > 0, ds, 1.0)), -np.inf)
    return np.exp((r * logs).sum(axis=0) / r.sum())


@dataclass
class MultiOptimum:
    """The point of highest overall desirability: coded and real values, D, and per response its
    prediction and individual desirability."""

    coded: dict[str, float]
    real: dict[str, float] | None
    desirability: float
    responses: dict[str, dict]
    reachable: bool
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return _json(dict(self.__dict__))


def desirability_multi(models: dict[str, RSMResult], goals: list[Goal], bounds_coded=None) -> MultiOptimum:
    """Maximise Design-Expert's overall desirability of several fitted surfaces (one per goal, on the same
    factors) inside the coded box. Deterministic: from the fixed starts of :func:`desirability_target`
    and the best grid points, a bounded least-squares pull towards every target (weighted by importance,
    in units of each acceptable half-range), then a bounded Powell search on -D."""
    if set(models) != {g.name for g in goals}:
        raise ValueError(f"one goal per model: models {sorted(models)}, goals {[g.name for g in goals]}")
    first = models[goals[0].name]
    names = list(first.names)
    for m in models.values():
        if list(m.names) != names:
            raise ValueError(f"every model must have the factors {names}")
    bounds = _bounds(first, bounds_coded)
    betas = {g.name: models[g.name].coefficients.to_numpy() for g in goals}

    def preds(x) -> np.ndarray:
        x = np.atleast_2d(x)
        return np.array([models[g.name].model_matrix(x) @ betas[g.name] for g in goals])

    def big_d(x) -> np.ndarray:
        y = preds(x)
        return overall_desirability([goal_desirability(y[i], g) for i, g in enumerate(goals)],
                                    [g.importance for g in goals])

    half = np.array([0.5 * (g.high - g.low) for g in goals])
    imp = np.array([g.importance for g in goals], float)
    aim = np.array([g.target for g in goals])

    def pull(x) -> float:
        return float(np.sum(imp * ((preds(x)[:, 0] - aim) / half) ** 2))

    grid = _grid(bounds)
    dg = big_d(grid)
    best_grid = grid[np.lexsort((np.arange(len(grid)), -dg))[:8]]
    starts = np.vstack([_starts(bounds), best_grid])
    box = [tuple(b) for b in bounds]
    best_x, best_d, best_pull = None, -1.0, np.inf
    for x0 in starts:
        x1 = optimize.minimize(pull, x0, method="L-BFGS-B", bounds=box).x
        x1 = np.clip(x1, bounds[:, 0], bounds[:, 1])
        candidates = [x1]
        if float(big_d(x1)[0]) > 0:  # Powell on a flat D = 0 wanders; only from inside the bands
            res = optimize.minimize(lambda x: -float(big_d(x)[0]), x1, method="Powell", bounds=box)
            candidates.append(np.clip(res.x, bounds[:, 0], bounds[:, 1]))
        for x in candidates:
            d, p = float(big_d(x)[0]), pull(x)
            if d > best_d + 1e-12 or (abs(d - best_d) <= 1e-12 and p < best_pull - 1e-12):
                best_x, best_d, best_pull = x, d, p
    y = preds(best_x)[:, 0]
    responses = {
        g.name: {"predicted": float(y[i]), "desirability": float(goal_desirability(y[i], g)),
                 "target": g.target, "low": g.low, "high": g.high, "weight": g.weight,
                 "importance": g.importance}
        for i, g in enumerate(goals)
    }
    coded = dict(zip(names, (float(v) for v in best_x), strict=True))
    real = real_point(first, best_x) if first.ranges else None
    notes = [] if best_d > 0 else [
        "no point of the box brings every response inside its acceptable range (D = 0); the point "
        "closest to every target (importance-weighted, in acceptable half-ranges) is given"]
    return MultiOptimum(coded, real, best_d, responses, best_d > 0, notes)
