"""Our pot's drop force at the paper's design points, beside EDEM's (the paper's Tables 4 and 6).

    python benchmarks/paper_factor_response.py --particle-radius-mm 2 --workers 1 --out coarse.json
    python benchmarks/paper_factor_response.py --workers 2 --seeds 0 1 --out fr.json --markdown fr.md

Runs the built-in latest pot card (or ``--card NAME@VERSION``), with ``--set PATH=VALUE`` card overrides
and the drop's particle-model overrides, at the 12 Plackett-Burman settings of the paper's Table 4 (nine
factors X1..X9 at coded -1/+1, decoded with the ranges of the shipped plan ``examples/paper.toml``) and
the 6 steepest-ascent settings of its Table 6 (X2, X4, X9 real, the other factors at mid-range): 18 drops
per packing seed, with the plan's ``[drop]`` settings (350 mm). Each point's card is derived from the base
card by the calibration's own point function (``workbench.calibration.simulate.PointSimulator``; X7 and X8
set two card paths each), and the points run through ``workbench.executors.run_points``, checkpointed in
``<out>.jsonl`` (a killed run resumes; the key covers the card, drop settings and software version).

The response is the ``sampled`` peak force (1 ms saves, the mean over save phases, the model the paper's
EDEM figures correspond to); ``instantaneous`` is recorded too, and the restitution coefficient from the
mass centre when the drop summary has a ``restitution_coefficient`` key. Reported (stdout, ``--out``
JSON, ``--markdown``): per run EDEM's force and ours (mean, sd over seeds); the main effects over Table 4
(mean at +1 minus mean at -1, Table 4's coding, which is the usual one for every factor: see
``workbench/calibration/data/README.md``); Pearson r and the OLS slope of ours on EDEM's over the 12
screening points and along Table 6, and both ranges along Table 6; and, as the paper's own noise
reference, the sd of the five Box-Behnken centre points of Table 8.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: the measurement model the comparison uses, and every one recorded per drop
RESPONSE_MODEL = "sampled"
MODELS = ("sampled", "instantaneous")
#: the drop summary key of the restitution coefficient from the mass centre (may not exist yet)
RESTITUTION_KEY = "restitution_coefficient"
FORCE_COLUMN = "impact_force_N"
#: Table 6 columns given in other units than the card's SI: factor -> factor to SI (X9 is in mm)
TABLE6_TO_SI = {"X9": 1e-3}
TABLES = ("table4", "table6")
#: simulated time after touch-down (ms) that covers the rebound (DropConfig's default)
REBOUND_MS = 35.0


# ---------------------------------------------------------------------------------------------- the data


def data_dir() -> Path:
    """The folder of the paper's tables shipped with the calibration."""
    import workbench.calibration

    return Path(workbench.calibration.__file__).parent / "data"


def read_table(name: str, folder: Path | None = None):
    """One of the shipped CSVs (``table4_plackett_burman``, ``table6_steepest_ascent``,
    ``table8_box_behnken``) as a pandas DataFrame."""
    import pandas as pd

    return pd.read_csv((folder or data_dir()) / f"{name}.csv")


def screening_settings(table4, factors) -> list[dict[str, float]]:
    """Table 4's runs as real factor values ``{name: value}`` (SI), decoded with each factor's range.

    ``factors``: the plan's factors (``name``, ``low``, ``high``), in any order; every one must be a
    column of the table."""
    from workbench.calibration import designs

    names = [f.name for f in factors]
    real = designs.to_real(table4[names].to_numpy(float), [(f.low, f.high) for f in factors])
    return [{n: float(v) for n, v in zip(names, row, strict=True)} for row in real]


def path_settings(table6, factors) -> list[dict[str, float]]:
    """Table 6's runs as real factor values (SI): its columns (X9 from mm), the other factors at mid-range."""
    rows = []
    for _, run in table6.iterrows():
        values = {}
        for f in factors:
            if f.name in table6.columns:
                values[f.name] = float(run[f.name]) * TABLE6_TO_SI.get(f.name, 1.0)
            else:
                values[f.name] = float(f.mid)
        rows.append(values)
    return rows


# ---------------------------------------------------------------------------------------------- analysis


def main_effects(coded, y, names) -> dict[str, float]:
    """Per factor, the mean response at coded +1 minus the mean at -1 (N). ``coded``: (runs, k) of
    -1/+1; ``y``: (runs,). Unbalanced columns (Table 4's X7) are fine: each level's own mean."""
    coded = np.asarray(coded, dtype=float)
    y = np.asarray(y, dtype=float)
    if coded.ndim != 2 or coded.shape[0] != y.shape[0] or coded.shape[1] != len(names):
        raise ValueError(f"coded must be (runs, {len(names)}), runs = len(y) = {len(y)}; got {coded.shape}")
    effects = {}
    for j, name in enumerate(names):
        hi, lo = coded[:, j] > 0, coded[:, j] < 0
        if not hi.any() or not lo.any():
            raise ValueError(f"factor {name}: needs runs at both -1 and +1")
        effects[name] = float(y[hi].mean() - y[lo].mean())
    return effects


def correlation(reference, ours) -> dict[str, float | None]:
    """Pearson r of ``ours`` against ``reference`` and the OLS slope of ``ours`` on ``reference``
    (N per N), same length >= 2. r is None where either series is constant, the slope where the
    reference is."""
    x = np.asarray(reference, dtype=float)
    y = np.asarray(ours, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or len(x) < 2:
        raise ValueError(f"need two series of equal length >= 2, got {x.shape} and {y.shape}")
    dx, dy = x - x.mean(), y - y.mean()
    sxx, syy, sxy = float(dx @ dx), float(dy @ dy), float(dx @ dy)
    slope = sxy / sxx if sxx > 0 else None
    r = sxy / math.sqrt(sxx * syy) if sxx > 0 and syy > 0 else None
    return {"r": r, "slope": slope}


def value_range(y) -> float:
    """max - min (N)."""
    y = np.asarray(y, dtype=float)
    return float(y.max() - y.min())


def centre_points(table8, names=("X2", "X4", "X9")) -> dict:
    """The Box-Behnken centre points (every factor coded 0): their forces, mean and sample sd (N)."""
    mask = (table8[list(names)].to_numpy(float) == 0).all(axis=1)
    y = table8.loc[mask, FORCE_COLUMN].to_numpy(float)
    return {
        "forces_N": [float(v) for v in y],
        "mean_N": float(y.mean()),
        "sd_N": float(y.std(ddof=1)),
        "range_N": value_range(y),
    }


def compare(table4, edem4, ours4, edem6, ours6, names) -> dict:
    """EDEM against ours: main effects over Table 4 (``table4``: the coded columns ``names``), r and
    slope over the screening points and along the path, both path ranges and their ratio."""
    coded = table4[list(names)].to_numpy(float)
    edem_fx = main_effects(coded, edem4, names)
    our_fx = main_effects(coded, ours4, names)
    edem_range, our_range = value_range(edem6), value_range(ours6)
    return {
        "main_effects_N": {n: {"edem": edem_fx[n], "ours": our_fx[n]} for n in names},
        "screening": {
            **correlation(edem4, ours4),
            "edem_mean_N": float(np.mean(edem4)),
            "ours_mean_N": float(np.mean(ours4)),
        },
        "path": {
            **correlation(edem6, ours6),
            "edem_range_N": edem_range,
            "ours_range_N": our_range,
            "range_fraction": our_range / edem_range if edem_range > 0 else None,
        },
    }


def mean_sd(values) -> tuple[float | None, float | None]:
    """Mean and sample sd of the non-None values (sd None below two values)."""
    v = [float(x) for x in values if x is not None]
    if not v:
        return None, None
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else None)


# ---------------------------------------------------------------------------------------------- simulation


def parse_sets(items: list[str]) -> dict[str, float]:
    """``--set PATH=VALUE`` items to ``{path: value}``; ValueError naming the bad item."""
    changes = {}
    for item in items:
        path, sep, value = item.partition("=")
        path = path.strip()
        if not sep or not path:
            raise ValueError(f"--set {item!r}: expected PATH=VALUE, e.g. bond.radius=1.5e-3")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"--set {item!r}: VALUE must be a number (SI units), got {value!r}") from None
        if not math.isfinite(number):
            raise ValueError(f"--set {item!r}: VALUE must be finite")
        if path in changes:
            raise ValueError(f"--set: {path!r} is given twice")
        changes[path] = number
    return changes


def prepare(args):
    """Plan, base card, drop settings, point context and point function; PlanError / CardError /
    ValueError on bad input."""
    from materials import Library
    from materials.versions import bump
    from workbench.calibration.checkpoints import point_context
    from workbench.calibration.plan import example_path, load_plan
    from workbench.calibration.simulate import PointSimulator, check_drop, drop_response
    from workbench.drop.config import DEFAULT_POT_CARD

    plan = load_plan(example_path("paper"))
    library = Library()
    card = library.resolve(args.card or DEFAULT_POT_CARD)
    sets = parse_sets(args.set or [])
    if sets:
        factor_paths = {p: f.name for f in plan.factors for p in f.paths}
        for path in sets:
            if path in factor_paths:
                raise ValueError(f"--set {path}: the paper's factor {factor_paths[path]} sets it per run")
            try:
                card.get(path)
            except Exception as exc:
                raise ValueError(f"--set {path}: not a parameter of card {card.ref}: {exc}") from None
        note = "paper factor response benchmark: " + ", ".join(f"{p}={v:g}" for p, v in sets.items())
        card = card.derive(sets, version=bump(card.version, "patch"), note=note)
    drop = dict(plan.drop)
    for key in ("particle_radius_mm", "contact_radius_mm", "packing", "assembly", "after_impact_ms"):
        value = getattr(args, key)
        if value is not None:
            drop[key] = value
    plan = plan.model_copy(update={"drop": drop, "new_version": bump(card.version, "minor")})
    plan.check_card(card)
    plate = check_drop(card, plan, library)
    context = point_context(card, plan, RESPONSE_MODEL, plate)
    fn = PointSimulator(card.to_json(), drop_response, args.device, plate.to_json())
    return plan, card, drop, context, fn


def make_points(settings: dict[str, list[dict]], seeds: list[int], context: dict) -> list[dict]:
    """One executor point per (table, run, seed), in that order."""
    return [
        {"values": values, "seed": int(s), "context": context}
        for table in TABLES
        for values in settings[table]
        for s in seeds
    ]


def run_rows(settings, edem, seeds, results) -> dict[str, list[dict]]:
    """Per table, per run: the settings, EDEM's force and ours per model (values over seeds, mean, sd),
    our restitution when the summaries have it. ``results``: in the order of :func:`make_points`."""
    it = iter(results)
    rows: dict[str, list[dict]] = {}
    for table in TABLES:
        rows[table] = []
        for i, values in enumerate(settings[table]):
            summaries = [next(it)["summary"] for _ in seeds]
            row = {"run": i + 1, "values": values, "edem_N": float(edem[table][i]), "seeds": list(seeds)}
            for model in MODELS:
                forces = [float(s["peak_force_N"][model]) for s in summaries]
                mean, sd = mean_sd(forces)
                row[model] = {"values_N": forces, "mean_N": mean, "sd_N": sd}
            if any(RESTITUTION_KEY in s for s in summaries):
                e = [s.get(RESTITUTION_KEY) for s in summaries]
                mean, sd = mean_sd(e)
                row["restitution"] = {"values": e, "mean": mean, "sd": sd}
            row["particle_count"] = summaries[0].get("particle_count")
            row["wall_time_s"] = [s.get("wall_time_s") for s in summaries]
            rows[table].append(row)
    return rows


# ---------------------------------------------------------------------------------------------- output


def _f(value, digits: int = 2, sign: bool = False) -> str:
    if value is None:
        return "-"
    return f"{value:+.{digits}f}" if sign else f"{value:.{digits}f}"


def markdown(report: dict) -> str:
    """The report as Markdown tables (forces in N)."""
    rows, analysis, meta = report["runs"], report["analysis"], report["meta"]
    restitution = any("restitution" in r for t in TABLES for r in rows[t])
    head = ["table", "run", "EDEM N", "ours N (sampled)", "sd N", "ours N (instantaneous)"]
    head += ["restitution"] if restitution else []
    lines = [
        f"Card {meta['card']} ({meta['card_hash'][:12]}), drop {json.dumps(meta['drop'])}, "
        f"seeds {meta['seeds']}, {meta['particle_count']} particles",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for table in TABLES:
        for r in rows[table]:
            ours, inst = r[RESPONSE_MODEL], r["instantaneous"]
            cells = [table, str(r["run"]), _f(r["edem_N"])]
            cells += [_f(ours["mean_N"]), _f(ours["sd_N"]), _f(inst["mean_N"])]
            if restitution:
                e = r.get("restitution")
                cells.append(_f(e["mean"], 3) if e else "-")
            lines.append("| " + " | ".join(cells) + " |")
    a = analysis[RESPONSE_MODEL]
    names = list(a["main_effects_N"])
    lines += [
        "",
        f"Main effects over Table 4 (mean at +1 - mean at -1, N; ours: {RESPONSE_MODEL})",
        "",
        "| | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
        "| EDEM | " + " | ".join(_f(a["main_effects_N"][n]["edem"], sign=True) for n in names) + " |",
        "| ours | " + " | ".join(_f(a["main_effects_N"][n]["ours"], sign=True) for n in names) + " |",
        "",
        "| comparison | sampled | instantaneous |",
        "|---|---|---|",
    ]
    b = analysis["instantaneous"]
    for label, key, sub, digits in (
        ("Table 4: r (ours vs EDEM)", "screening", "r", 3),
        ("Table 4: OLS slope (ours on EDEM)", "screening", "slope", 3),
        (f"Table 4: mean N (EDEM {a['screening']['edem_mean_N']:.2f})", "screening", "ours_mean_N", 2),
        ("Table 6: r", "path", "r", 3),
        ("Table 6: OLS slope", "path", "slope", 3),
        (f"Table 6: range N (EDEM {a['path']['edem_range_N']:.2f})", "path", "ours_range_N", 2),
        ("Table 6: our range / EDEM's", "path", "range_fraction", 3),
    ):
        lines.append(f"| {label} | {_f(a[key][sub], digits)} | {_f(b[key][sub], digits)} |")
    noise = report["noise"]
    centre = noise["paper_centre_points"]
    lines += [
        "",
        f"Noise reference: the paper's five Box-Behnken centre points (Table 8) "
        f"{', '.join(f'{v:.2f}' for v in centre['forces_N'])} N: "
        f"sd {centre['sd_N']:.2f} N, range {centre['range_N']:.2f} N.",
    ]
    if noise.get("our_seed_sd_N") is not None:
        lines.append(
            f"Ours over {len(meta['seeds'])} packing seeds: pooled sd {noise['our_seed_sd_N']:.2f} N "
            f"({RESPONSE_MODEL}) over the 18 runs."
        )
    after = meta["drop"].get("after_impact_ms")
    if restitution and after is not None and after < REBOUND_MS:
        lines.append(
            f"Restitution: the drop runs {after:g} ms after touch-down, which can end before the pot has "
            f"left the plate (the gapped pot's contact lasts about 21 ms); --after-impact-ms {REBOUND_MS:g} "
            "gives the whole rebound (the peak forces come within the first milliseconds)."
        )
    lines.append(
        f"\n{meta['drops']} drops ({meta['resumed']} from the checkpoint), {meta['wall_s']:.0f} s wall, "
        f"workers: {meta['workers']}."
    )
    return "\n".join(lines)


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1, help="drops at a time (default 1)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="packing seeds (default 0), mean over")
    ap.add_argument("--card", default=None, help="pot card NAME@VERSION (default: latest sunflower-pot-50)")
    ap.add_argument("--set", action="append", metavar="PATH=VALUE",
                    help="card override (SI), e.g. --set particle_model.contact_radius=1.1e-3; repeatable")
    ap.add_argument("--particle-radius-mm", type=float, default=None, help="particle radius, mm")
    ap.add_argument("--contact-radius-mm", type=float, default=None, help="contact radius, mm")
    ap.add_argument("--packing", choices=("simple_cubic", "fcc", "hcp", "random"), default=None)
    ap.add_argument("--assembly", choices=("touching", "gapped"), default=None)
    ap.add_argument("--after-impact-ms", type=float, default=None,
                    help="simulated after touch-down, ms (default: the plan's [drop], 10 ms)")
    ap.add_argument("--device", default="cpu", help="'cpu' or 'cuda:N'")
    ap.add_argument("--out", type=Path, default=Path("paper_factor_response.json"),
                    help=".json report; the checkpoint is <out>.jsonl beside it")
    ap.add_argument("--markdown", type=Path, default=None, help="also write the tables to this .md file")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be at least 1, got {args.workers}")
    if any(s < 0 for s in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        ap.error(f"--seeds must be distinct non-negative integers, got {args.seeds}")
    if args.out.suffix.lower() != ".json":
        ap.error(f"--out must end in .json, got {args.out}")
    for opt, path in (("--out", args.out), ("--markdown", args.markdown)):
        if path is not None and str(path.parent) and not path.parent.is_dir():
            ap.error(f"{opt}: folder {path.parent} does not exist")
    for opt in ("particle_radius_mm", "contact_radius_mm"):
        value = getattr(args, opt)
        if value is not None and not (math.isfinite(value) and value > 0):
            ap.error(f"--{opt.replace('_', '-')} must be a positive length in mm, got {value}")

    from materials import CardError
    from workbench.atomic import atomic_write
    from workbench.calibration.plan import PlanError
    from workbench.devices import check_device
    from workbench.executors import CheckpointError, PointFailed, load_checkpoint, point_key, run_points

    try:
        check_device(args.device, "--device")
        plan, card, drop, context, fn = prepare(args)
    except (PlanError, CardError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    names = [f.name for f in plan.factors]
    table4 = read_table("table4_plackett_burman")
    table6 = read_table("table6_steepest_ascent")
    table8 = read_table("table8_box_behnken")
    settings = {
        "table4": screening_settings(table4, plan.factors),
        "table6": path_settings(table6, plan.factors),
    }
    edem = {"table4": table4[FORCE_COLUMN].to_numpy(float), "table6": table6[FORCE_COLUMN].to_numpy(float)}
    points = make_points(settings, args.seeds, context)
    checkpoint = args.out.with_suffix(args.out.suffix + ".jsonl")
    try:
        resumed = len({point_key(p) for p in points} & set(load_checkpoint(checkpoint)))
    except CheckpointError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{len(points)} drops of {card.ref}, {args.workers} at a time; checkpoint {checkpoint}; "
          f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        results = run_points(fn, points, checkpoint=checkpoint, workers=args.workers,
                             progress=sys.stderr.isatty(), label="paper factor response")
    except (PointFailed, CheckpointError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    rows = run_rows(settings, edem, args.seeds, results)
    analysis = {
        model: compare(table4, edem["table4"], [r[model]["mean_N"] for r in rows["table4"]],
                       edem["table6"], [r[model]["mean_N"] for r in rows["table6"]], names)
        for model in MODELS
    }
    sds = [r[RESPONSE_MODEL]["sd_N"] for t in TABLES for r in rows[t]]
    sds = [v for v in sds if v is not None]
    report = {
        "meta": {
            "card": card.ref,
            "card_hash": card.content_hash,
            "set": parse_sets(args.set or []),
            "drop": drop,
            "measurement_model": RESPONSE_MODEL,
            "seeds": list(args.seeds),
            "particle_count": rows["table4"][0]["particle_count"],
            "drops": len(points),
            "resumed": resumed,
            "workers": args.workers,
            "device": args.device,
            "wall_s": wall,  # of this invocation (drops resumed from the checkpoint cost nothing)
            "git_commit": _git_commit(),
            "machine": platform.node(),
            "cpu_count": os.cpu_count(),
            "restitution_recorded": any("restitution" in r for t in TABLES for r in rows[t]),
        },
        "runs": rows,
        "analysis": analysis,
        "noise": {
            "paper_centre_points": centre_points(table8),
            "our_seed_sd_N": float(np.sqrt(np.mean(np.square(sds)))) if sds else None,
        },
    }
    text = markdown(report)
    atomic_write(args.out, json.dumps(report, indent=1))
    if args.markdown is not None:
        atomic_write(args.markdown, text + "\n")
    print(text)
    print(f"\nwritten to {args.out}" + (f" and {args.markdown}" if args.markdown else ""), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
