"""Compare designs: the table across parts and conditions, the ranking, the plots, the summary file.

- ``comparison.csv``: one row per condition run (``TABLE_COLUMNS``), grid order.
- ``ranking.csv``: per part, the ranking metric's mean, worst and best over its conditions, ranked by
  the mean in the metric's better direction (``metrics.METRICS``) unless the study names an order.
- ``plots/<variable>.png``: for each condition variable with more than one value, every metric
  against it, one line per part (mean over the other variables) over the individual runs (dots).
- ``uncertainty.csv`` and ``plots/uncertainty.png``: per part and metric, the mean and the 90 %
  interval over the study's realisations (:func:`uncertainty`), and how often the first-ranked part
  beats the second (:func:`ranking_confidence`).
- ``study.json``: the resolved study, the rows, the ranking, the uncertainty, the ranking confidence,
  the card samples, the worst case and the files.
Every file is written atomically (a temporary file in the same folder, then ``os.replace``).

A *realisation* is one (card sample, packing seed) pair: the whole condition grid run on one card
drawn from the calibration's solution set (``pot.card_samples``; without it, the card itself) with one
packing seed (``replicate``). Its value of a metric is the mean over the part's conditions, the
number the ranking ranks by; so the interval says how much the calibration's non-uniqueness and the
packing move that number, not how the conditions differ (the table and the plots show that).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from workbench.atomic import atomic_write as _atomic_write
from workbench.impact.metrics import METRICS

#: condition columns of the table, then the metrics, then where the run's data is
CONDITION_COLUMNS = [
    "part",
    "drop_height_mm",
    "impact_speed_m_s",
    "tilt_deg",
    "offset_x_mm",
    "offset_y_mm",
    "phase_ms",
    "replicate",
]
TABLE_COLUMNS = [
    *CONDITION_COLUMNS,
    *METRICS,
    "broken_bottom_fraction",
    "broken_middle_fraction",
    "broken_top_fraction",
    "contact_until_end",
    "result_file",
]
#: the columns a card sample adds after the condition columns (then one ``card_<factor>`` per factor)
CARD_COLUMNS = ["card_sample", "card_sample_k", "pot_card_hash"]
#: the interval reported per part and metric: these quantiles of the realisations' values
QUANTILES = (0.05, 0.95)
INTERVAL = {
    "level": 0.9,
    "quantiles": list(QUANTILES),
    "method": "numpy.quantile, method 'linear' (Hyndman-Fan type 7)",
    "over": "realisations: (card sample, packing seed) pairs, each the mean of the metric over the "
    "part's conditions; mean: over all the part's runs",
}
#: condition variables that plots are drawn against (the speed stands in for velocity vectors)
PLOT_VARIABLES = ["drop_height_mm", "impact_speed_m_s", "tilt_deg", "offset_x_mm", "offset_y_mm", "phase_ms"]


def atomic_write(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`workbench.atomic.atomic_write`), creating its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return _atomic_write(path, data)


def order_of(metric: str, order: str | None) -> str:
    """'ascending' (smaller first) or 'descending' for ranking by ``metric``."""
    if metric not in METRICS:
        raise ValueError(f"rank_by: unknown metric {metric!r}; allowed: {', '.join(METRICS)}")
    if order is not None:
        return order
    return "ascending" if METRICS[metric][2] == "lower" else "descending"


def rank(rows: list[dict], metric: str, order: str | None = None) -> list[dict]:
    """Per part: mean, worst, best and count of ``metric`` over its rows; best part first (rank 1)."""
    direction = order_of(metric, order)
    sign = 1.0 if direction == "ascending" else -1.0
    parts: dict[str, list[float]] = {}
    for row in rows:
        parts.setdefault(row["part"], []).append(float(row[metric]))
    table = []
    for part, values in parts.items():
        a = np.asarray(values)
        worst = a.max() if sign > 0 else a.min()
        best = a.min() if sign > 0 else a.max()
        table.append(
            {
                "part": part,
                "metric": metric,
                "order": direction,
                "mean": float(a.mean()),
                "worst": float(worst),
                "best": float(best),
                "count": int(a.size),
            }
        )
    table.sort(key=lambda r: (sign * r["mean"], r["part"]))
    for k, r in enumerate(table, start=1):
        r["rank"] = k
    return table


def worst_row(rows: list[dict], metric: str, order: str | None = None) -> dict | None:
    """The row with the worst value of ``metric`` (largest when smaller is better)."""
    if not rows:
        return None
    sign = 1.0 if order_of(metric, order) == "ascending" else -1.0
    return max(rows, key=lambda r: sign * float(r[metric]))


def realisation(row: dict) -> tuple[int, int]:
    """The (card sample, packing replicate) a row belongs to; -1 for the card itself."""
    sample = row.get("card_sample")
    return (-1 if sample is None else int(sample), int(row.get("replicate", 0)))


def realisation_means(rows: list[dict], metric: str) -> dict[str, dict[tuple[int, int], float]]:
    """Per part, per realisation (:func:`realisation`): the mean of ``metric`` over its rows."""
    groups: dict[str, dict[tuple[int, int], list[float]]] = {}
    for row in rows:
        groups.setdefault(row["part"], {}).setdefault(realisation(row), []).append(float(row[metric]))
    return {part: {k: float(np.mean(v)) for k, v in sorted(g.items())} for part, g in groups.items()}


def uncertainty(rows: list[dict], quantiles: tuple[float, float] = QUANTILES) -> dict[str, dict]:
    """Per part: ``uncertainty`` -> metric -> ``mean`` (over all the part's runs), ``low`` and ``high``
    (the ``quantiles`` of its realisations' values, see the module docstring), with the number of
    ``realisations`` and ``runs``."""
    out: dict[str, dict] = {}
    parts = list(dict.fromkeys(r["part"] for r in rows))
    for metric in METRICS:
        means = realisation_means(rows, metric)
        for part in parts:
            values = np.array(list(means[part].values()))
            runs = np.array([float(r[metric]) for r in rows if r["part"] == part])
            low, high = np.quantile(values, quantiles, method="linear")
            entry = out.setdefault(
                part, {"uncertainty": {}, "realisations": int(values.size), "runs": int(runs.size)}
            )
            entry["uncertainty"][metric] = {
                "mean": float(runs.mean()),
                "low": float(low),
                "high": float(high),
            }
    return out


def ranking_confidence(rows: list[dict], ranking: list[dict]) -> dict | None:
    """How often the first-ranked part beats the second, paired by realisation (card sample and
    packing seed): ``value`` = the fraction of the realisations both parts ran in which the first's
    ranking metric (its mean over the conditions) is strictly better than the second's, 0 to 1.
    None with fewer than two parts."""
    if len(ranking) < 2:
        return None
    first, second = ranking[0]["part"], ranking[1]["part"]
    metric, order = ranking[0]["metric"], ranking[0]["order"]
    means = realisation_means(rows, metric)
    pairs = sorted(set(means[first]) & set(means[second]))
    if not pairs:
        return None
    sign = 1.0 if order == "ascending" else -1.0
    wins = sum(1 for k in pairs if sign * means[first][k] < sign * means[second][k])
    return {
        "value": wins / len(pairs),
        "first": first,
        "second": second,
        "metric": metric,
        "order": order,
        "wins": wins,
        "pairs": len(pairs),
        "paired_by": "card sample and packing seed (replicate)",
    }


def card_factors(rows: list[dict]) -> list[str]:
    """The factor names of the card samples' values in ``rows`` (first-seen order)."""
    names: dict[str, None] = {}
    for row in rows:
        for name in row.get("card_values") or {}:
            names.setdefault(name, None)
    return list(names)


def table_columns(rows: list[dict]) -> list[str]:
    """``TABLE_COLUMNS``, with the card-sample columns after the conditions when rows have them."""
    factors = card_factors(rows)
    if not any(r.get("card_sample") is not None for r in rows):
        return list(TABLE_COLUMNS)
    at = len(CONDITION_COLUMNS)
    extra = [*CARD_COLUMNS, *(f"card_{n}" for n in factors)]
    return [*TABLE_COLUMNS[:at], *extra, *TABLE_COLUMNS[at:]]


def flat_rows(rows: list[dict]) -> list[dict]:
    """Rows with each card value as its own ``card_<factor>`` column."""
    return [
        {**r, **{f"card_{n}": v for n, v in (r.get("card_values") or {}).items()}} for r in rows
    ]


def _csv(rows: list[dict], columns: list[str]) -> bytes:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: ("" if row.get(c) is None else row.get(c)) for c in columns})
    return buf.getvalue().encode("utf-8")


def plot_metrics(rows: list[dict], folder: Path) -> list[Path]:
    """One PNG per varying condition variable: every metric against it, a line per part."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    parts = list(dict.fromkeys(r["part"] for r in rows))
    metrics = list(METRICS)
    heights = any(r.get("drop_height_mm") is not None for r in rows)
    for variable in PLOT_VARIABLES:
        if variable == "impact_speed_m_s" and heights:  # the speed follows from the height
            continue
        values = [r.get(variable) for r in rows]
        if any(v is None for v in values) or len(set(values)) < 2:
            continue
        cols = 4
        rows_n = int(np.ceil(len(metrics) / cols))
        fig, axes = plt.subplots(rows_n, cols, figsize=(4.0 * cols, 3.2 * rows_n), squeeze=False)
        for ax, metric in zip(axes.flat, metrics, strict=False):
            for part in parts:
                mine = [r for r in rows if r["part"] == part]
                x = np.array([float(r[variable]) for r in mine])
                y = np.array([float(r[metric]) for r in mine])
                line = ax.plot(
                    np.unique(x), [y[x == u].mean() for u in np.unique(x)], marker="o", label=part
                )[0]
                ax.scatter(x, y, s=10, alpha=0.4, color=line.get_color())
            description, unit, _ = METRICS[metric]
            ax.set_title(description, fontsize=8)
            ax.set_xlabel(variable)
            ax.set_ylabel(f"{metric} ({unit})", fontsize=8)
            ax.grid(alpha=0.3)
        for ax in list(axes.flat)[len(metrics) :]:
            ax.axis("off")
        axes.flat[0].legend(fontsize=7)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90)
        plt.close(fig)
        written.append(atomic_write(folder / f"{variable}.png", buf.getvalue()))
    return written


def plot_uncertainty(rows: list[dict], spread: dict, confidence: dict | None, folder: Path) -> Path:
    """``uncertainty.png``: per metric, each part's realisation values (dots), its mean (bar centre)
    and 90 % interval (error bar); the title gives the ranking confidence."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parts = list(spread)
    metrics = list(METRICS)
    cols = 4
    rows_n = int(np.ceil(len(metrics) / cols))
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.0 * cols, 3.2 * rows_n), squeeze=False)
    for ax, metric in zip(axes.flat, metrics, strict=False):
        means = realisation_means(rows, metric)
        for i, part in enumerate(parts):
            u = spread[part]["uncertainty"][metric]
            values = list(means[part].values())
            ax.scatter(np.full(len(values), i, float) + 0.12, values, s=12, alpha=0.6, color="tab:gray")
            ax.errorbar(
                [i], [u["mean"]], yerr=[[u["mean"] - u["low"]], [u["high"] - u["mean"]]],
                fmt="o", capsize=5, color=f"C{i}",
            )
        description, unit, _ = METRICS[metric]
        ax.set_title(description, fontsize=8)
        ax.set_xticks(range(len(parts)), parts, fontsize=7)
        ax.set_ylabel(f"{metric} ({unit})", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.axis("off")
    n = max(v["realisations"] for v in spread.values())
    title = f"mean and 90 % interval (5 %, 95 % quantiles) over {n} realisations (card sample x seed)"
    if confidence is not None:
        title += (
            f"; {confidence['first']} beats {confidence['second']} by {confidence['metric']} in "
            f"{confidence['wins']} of {confidence['pairs']} (ranking confidence {confidence['value']:.2f})"
        )
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return atomic_write(folder / "uncertainty.png", buf.getvalue())


def uncertainty_rows(spread: dict) -> list[dict]:
    """``uncertainty.csv``'s rows: one per part and metric."""
    return [
        {"part": part, "metric": metric, **u, "realisations": entry["realisations"], "runs": entry["runs"]}
        for part, entry in spread.items()
        for metric, u in entry["uncertainty"].items()
    ]


def write_outputs(
    plan, rows: list[dict], ranking: list[dict], spread: dict | None = None, confidence: dict | None = None
) -> dict[str, Path]:
    """The comparison CSV, the ranking CSV, the uncertainty CSV and the plots under the plan's folder."""
    out = plan.out
    spread = uncertainty(rows) if spread is None else spread
    files = {
        "comparison": atomic_write(out / "comparison.csv", _csv(flat_rows(rows), table_columns(rows))),
        "ranking": atomic_write(
            out / "ranking.csv",
            _csv(ranking, ["rank", "part", "metric", "order", "mean", "worst", "best", "count"]),
        ),
        "uncertainty": atomic_write(
            out / "uncertainty.csv",
            _csv(uncertainty_rows(spread), ["part", "metric", "mean", "low", "high", "realisations", "runs"]),
        ),
    }
    for path in plot_metrics(rows, out / "plots"):
        files[f"plot_{path.stem}"] = path
    if max(v["realisations"] for v in spread.values()) > 1:
        files["plot_uncertainty"] = plot_uncertainty(rows, spread, confidence, out / "plots")
    return files


def write_summary(plan, rows, ranking, worst, files, spread=None, confidence=None) -> Path:
    spread = uncertainty(rows) if spread is None else spread
    data = {
        "study": plan.study.model_dump(mode="json"),
        "rank_by": plan.study.study.rank_by,
        "ranking": ranking,
        "parts": spread,
        "interval": INTERVAL,
        "ranking_confidence": None if confidence is None else confidence["value"],
        "ranking_pairs": confidence,
        "card_samples": [s.summary() for s in getattr(plan, "card_samples", [])],
        "worst": worst,
        "rows": rows,
        "files": {k: str(v) for k, v in files.items()},
        "notes": plan.notes,
    }
    text = json.dumps(data, indent=2, sort_keys=True, default=str, allow_nan=False)
    return atomic_write(plan.out / "study.json", text.encode("utf-8"))


#: short column headers of the printed table
SHORT = {
    "part": "part",
    "drop_height_mm": "h mm",
    "impact_speed_m_s": "v m/s",
    "tilt_deg": "tilt",
    "offset_x_mm": "dx mm",
    "offset_y_mm": "dy mm",
    "phase_ms": "phase ms",
    "replicate": "rep",
    "card_sample": "card",
    "peak_force_N": "peak N",
    "mean_force_N": "mean N",
    "impulse_Ns": "J N s",
    "max_pressure_Pa": "p max Pa",
    "mean_pressure_Pa": "p mean Pa",
    "contact_duration_s": "contact ms",
    "bonds_broken_fraction": "broken %",
    "exit_speed_m_s": "exit m/s",
}
_SCALE = {"contact_duration_s": 1e3, "bonds_broken_fraction": 100.0}


def varying(rows: list[dict], columns: list[str]) -> list[str]:
    """The columns whose value differs between rows (the part column always)."""
    return [c for c in columns if c == "part" or len({repr(r.get(c)) for r in rows}) > 1]


def print_table(
    console,
    rows: list[dict],
    ranking: list[dict],
    metric: str,
    spread: dict | None = None,
    confidence: dict | None = None,
) -> None:
    """The comparison (condition columns that vary, every metric), the ranking, and the per-part
    means with their 90 % intervals and the ranking confidence, as rich tables."""
    from rich.table import Table

    table = Table(title="impact comparison", header_style="bold", pad_edge=False)
    severity = "drop_height_mm" if rows and rows[0].get("drop_height_mm") is not None else "impact_speed_m_s"
    conditions = [c for c in CONDITION_COLUMNS if c not in ("drop_height_mm", "impact_speed_m_s")]
    conditions.insert(1, severity)
    if any(r.get("card_sample") is not None for r in rows):
        conditions.append("card_sample")
    shown = [*varying(rows, conditions), *METRICS]
    for c in shown:
        table.add_column(
            SHORT[c], justify="left" if c == "part" else "right", style="bold" if c == metric else None
        )
    for row in rows:
        table.add_row(*[_fmt(None if row.get(c) is None else row[c] * _SCALE.get(c, 1)) for c in shown])
    console.print(table)
    rt = Table(title=f"ranking by {metric} ({ranking[0]['order'] if ranking else ''})", header_style="bold")
    for c in ("rank", "part", "mean", "worst", "best", "count"):
        rt.add_column(c, justify="left" if c == "part" else "right")
    for r in ranking:
        rt.add_row(
            str(r["rank"]), r["part"], *[_fmt(r[k]) for k in ("mean", "worst", "best")], str(r["count"])
        )
    console.print(rt)
    spread = uncertainty(rows) if spread is None and rows else spread
    if not spread:
        return
    n = max(v["realisations"] for v in spread.values())
    ut = Table(
        title=f"mean [90 % interval: 5 %, 95 % quantiles] over {n} realisations (card sample x seed), "
        "each the mean over the part's conditions",
        header_style="bold",
    )
    ut.add_column("metric")
    for part in spread:
        ut.add_column(part, justify="right")
    for m in METRICS:
        scale = _SCALE.get(m, 1)
        cells = []
        for part in spread:
            u = spread[part]["uncertainty"][m]
            cells.append(f"{_fmt(u['mean'] * scale)} [{_fmt(u['low'] * scale)}, {_fmt(u['high'] * scale)}]")
        ut.add_row(SHORT[m], *cells, style="bold" if m == metric else None)
    console.print(ut)
    if confidence is not None:
        console.print(
            f"ranking confidence: {confidence['first']} beats {confidence['second']} by "
            f"{confidence['metric']} in {confidence['wins']} of {confidence['pairs']} realisations "
            f"(paired by card sample and seed): {confidence['value']:.2f}"
        )


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
