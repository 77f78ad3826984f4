"""The one-dimensional design question on real simulations: a brute-force sweep of the jaw angle against
`run_design` with at most half its simulations (issue 21, the Must on one dimension).

    python benchmarks/design_sweep.py --out /tmp/design-sweep [--radius-mm 3] [--angles 16] [--budget 8]
        [--heights-mm 100 200 300 400] [--tilts-deg 0] [--objective ground_peak_force_N] [--seed 0]
        [--workers 2] [--json FILE]

The defaults are the question `docs/design.md` ("One dimension") reports: four upright drops over the
example's heights, the least mean landing force, upright in all of them.

The question is the shipped example's sequence (`workbench/design/examples/duckbill.toml`: the pot falls
into the CLOSED sample duckbill, the jaws open 30 ms after the touch at 300 deg/s to the design's jaw
angle, the pot falls onto the steel ground 60 mm below the beak and settles, `[simulation.settle]`) with
the jaw angle alone (0-30 degrees, continuous), the card itself (one realisation), the conditions given
here, the objective's mean over the conditions, upright in at least 90 % of them.

1. The sweep: ``--angles`` angles evenly over 0-30 degrees (both ends), each design evaluated exactly as
   `workbench design` evaluates one (`workbench.design.evaluation.ImpactEvaluation`: its impact study by
   `run_study`, read by `outcome`); its best is the feasible angle of least objective.
2. The optimiser: `run_design` on the same question with ``--budget`` designs (at most half the sweep's).

Every metric of every angle is printed (the peak force on the part, the ground's, the exit speed, the
tilt, the verdict) so that one sees whether the objective depends on the angle at all. CPU seconds are
the process's and its reaped workers' (`resource.getrusage`, self + children): core-seconds, which do
not depend on how many other processes shared the machine. Both steps checkpoint in ``--out``: a rerun
resumes (and then counts no CPU for what it did not simulate again).
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from workbench.design import parse_design, run_design
from workbench.design.evaluation import ImpactEvaluation, impact_study, outcome
from workbench.design.space import design_space

#: the metrics printed per angle (mean over the conditions; None where no run has one)
KEPT = ("held_by_part", "drop_height_mm", "tilt_deg", "settled")
SHOWN = ("peak_force_N", "ground_peak_force_N", "exit_speed_m_s", "final_tilt_deg", "upright_fraction")


def question(
    radius_mm: float | None,
    heights_mm: list[float],
    tilts_deg: list[float],
    objective: str,
    budget: int,
    seed: int = 0,
    max_ms: float = 1000.0,
    statistic: str = "mean",
    q: float | None = None,
) -> dict:
    """The one-dimensional question as a design dict (the example's sequence; module docstring)."""
    pot = {"card": "sunflower-pot-50", "tilt_axis": "x"}
    if radius_mm is not None:
        pot["particle_radius_mm"] = radius_mm
    obj = {"metric": objective, "statistic": statistic}
    if q is not None:
        obj["q"] = q
    return {
        "design": {
            "name": "jaw-1d",
            "seed": seed,
            "evaluations": budget,
            "sampler": "auto",
            "record_best": False,
        },
        "parameters": [{"name": "jaw_angle_deg", "low": 0.0, "high": 30.0}],
        "part": {
            "name": "duckbill",
            "sample": "duckbill_planter",
            "card": "q235-steel",
            "motion": {"kind": "open", "start_ms": 30.0, "angular_velocity_deg_s": 300.0},
        },
        "pot": pot,
        "conditions": {"drop_height_mm": list(heights_mm), "tilt_deg": list(tilts_deg)},
        "simulation": {
            "output_interval_ms": 1.0,
            "ground": {"card": "q235-steel", "below_part_mm": 60.0},
            "settle": {"max_ms": max_ms},
        },
        "study": {"upright_tilt_deg": 30.0},
        "objectives": [obj],
        "constraints": [
            {"metric": "upright_fraction", "statistic": "mean", "at_least": 0.9, "probability": 1.0}
        ],
    }


def cpu_seconds() -> float:
    """CPU seconds of this process and its reaped children (user + system)."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _mean(rows: list[dict], metric: str) -> float | None:
    values = [float(r[metric]) for r in rows if r.get(metric) is not None]
    return float(np.mean(values)) if values else None


def sweep(spec, angles, out: Path, evaluate, parallel: int = 1) -> list[dict]:
    """Every angle evaluated as `workbench design` evaluates a design (``parallel`` designs at a time,
    each on the evaluation's own workers): per angle its outcome, the means of SHOWN and its runs."""
    space = design_space(spec)
    label = spec.objectives[0].label

    def one(a: float) -> dict:
        values = space.design({"jaw_angle_deg": float(a)})
        design = space.design_id(values)
        rows = evaluate(impact_study(spec, space.part(values), design), out / design)
        oc = outcome(rows, spec)
        return {
            "jaw_angle_deg": float(a),
            "objective": oc.objectives[label],
            "feasible": oc.feasible,
            "runs": oc.runs,
            **{m: _mean(rows, m) for m in SHOWN},
            "held": sum(bool(r.get("held_by_part")) for r in rows),
            "rows": [{m: r.get(m) for m in (*SHOWN, *KEPT)} for r in rows],
        }

    with ThreadPoolExecutor(max(1, parallel)) as pool:
        return list(pool.map(one, [float(a) for a in angles]))


def best_of(table: list[dict], direction: str) -> dict | None:
    feasible = [t for t in table if t["feasible"] and t["objective"] is not None]
    if not feasible:
        return None
    sign = 1.0 if direction == "minimize" else -1.0
    return min(feasible, key=lambda t: sign * t["objective"])


def run(args) -> dict:
    data = question(
        args.radius_mm, args.heights_mm, args.tilts_deg, args.objective, args.budget, args.seed, args.max_ms
    )
    spec = parse_design(data)
    out = Path(args.out)
    evaluate = ImpactEvaluation(workers=args.workers, progress=False)
    angles = np.linspace(0.0, 30.0, args.angles)

    cpu, wall = cpu_seconds(), time.perf_counter()
    table = sweep(spec, angles, out / "sweep", evaluate, args.parallel)
    sweep_cpu, sweep_wall = cpu_seconds() - cpu, time.perf_counter() - wall
    direction = spec.objectives[0].resolved_direction
    best = best_of(table, direction)
    report = {
        "question": data,
        "sweep": [{k: v for k, v in t.items() if k != "rows"} for t in table],
        "sweep_rows": {t["jaw_angle_deg"]: t["rows"] for t in table},
        "sweep_best": best,
        "sweep_simulations": sum(t["runs"] for t in table),
        "sweep_cpu_s": sweep_cpu,
        "sweep_wall_s": sweep_wall,
    }
    if args.sweep_only:
        return report

    cpu, wall = cpu_seconds(), time.perf_counter()
    result = run_design(spec, out / "design", workers=args.workers, progress=False, record_best=False)
    design_cpu, design_wall = cpu_seconds() - cpu, time.perf_counter() - wall
    found = result.best
    label = spec.objectives[0].label
    report |= {
        "design_best": None
        if found is None
        else {
            "jaw_angle_deg": found["parameters"]["jaw_angle_deg"],
            "objective": found["objectives"][label],
            "feasible": found["feasible"],
        },
        "design_history": [
            {"jaw_angle_deg": h.get("jaw_angle_deg"), "objective": h.get(label), "state": h.get("state")}
            for h in result.summary["history"]
        ],
        "design_evaluations": result.evaluations,
        "design_simulations": result.simulations,
        "design_cpu_s": design_cpu,
        "design_wall_s": design_wall,
        "bounds": result.summary["bounds"],
    }
    if best is not None and found is not None:
        report["angle_difference_deg"] = abs(found["parameters"]["jaw_angle_deg"] - best["jaw_angle_deg"])
    return report


def _fmt(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _angle(b: dict | None) -> str:
    if b is None:
        return "none feasible"
    value = "-" if b["objective"] is None else format(b["objective"], ".4g")
    return f"{b['jaw_angle_deg']:.2f} deg ({value}, feasible {b['feasible']})"


def print_report(r: dict) -> None:
    q = r["question"]
    print(
        f"spheres {q['pot'].get('particle_radius_mm', 'card')} mm; "
        f"heights {q['conditions']['drop_height_mm']} mm; "
        f"tilts {q['conditions']['tilt_deg']} deg; objective {q['objectives'][0]['metric']} "
        f"({q['objectives'][0]['statistic']})"
    )
    print()
    print(
        "| jaw deg | objective | part peak N | ground peak N | exit m/s | final tilt deg | upright | held "
        "| feasible |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")

    f = _fmt
    for t in r["sweep"]:
        print(
            f"| {t['jaw_angle_deg']:.1f} | {f(t['objective'], '.3f')} | {f(t['peak_force_N'], '.2f')} | "
            f"{f(t['ground_peak_force_N'], '.2f')} | {f(t['exit_speed_m_s'], '.3f')} | "
            f"{f(t['final_tilt_deg'], '.1f')} | {f(t['upright_fraction'], '.2f')} | {t['held']} | "
            f"{t['feasible']} |"
        )
    print()
    b = r["sweep_best"]
    print(
        f"sweep: {r['sweep_simulations']} simulations, {r['sweep_cpu_s']:.0f} CPU s, "
        f"{r['sweep_wall_s']:.0f} s wall; best {_angle(b)}"
    )
    if "design_best" not in r:
        return
    d = r["design_best"]
    print(
        f"run_design: {r['design_evaluations']} designs, {r['design_simulations']} simulations, "
        f"{r['design_cpu_s']:.0f} CPU s, {r['design_wall_s']:.0f} s wall; best {_angle(d)}"
    )
    print(
        "  history: "
        + ", ".join(
            f"{h['jaw_angle_deg']:.2f} deg -> {_fmt(h['objective'], '.3f')}"
            for h in r["design_history"]
            if h["jaw_angle_deg"] is not None
        )
    )
    if "angle_difference_deg" in r:
        print(
            f"angle difference {r['angle_difference_deg']:.2f} deg "
            f"(within 2: {r['angle_difference_deg'] <= 2.0}); "
            f"simulations {r['design_simulations']} of the sweep's {r['sweep_simulations']} "
            f"(at most half: {r['design_simulations'] <= r['sweep_simulations'] // 2})"
        )
    for b in r["bounds"]:
        print("bound:", b["note"])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--radius-mm", type=float, default=3.0)
    ap.add_argument("--angles", type=int, default=16)
    ap.add_argument("--budget", type=int, default=8)
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[100.0, 200.0, 300.0, 400.0])
    ap.add_argument("--tilts-deg", type=float, nargs="+", default=[0.0])
    ap.add_argument("--objective", default="ground_peak_force_N")
    ap.add_argument("--max-ms", type=float, default=1000.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--parallel", type=int, default=1, help="sweep designs run at a time")
    ap.add_argument("--sweep-only", action="store_true", help="the sweep alone (no run_design)")
    ap.add_argument("--json", default=None, help="write the whole report here")
    args = ap.parse_args(argv)
    r = run(args)
    print_report(r)
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2, default=str))


if __name__ == "__main__":
    main()
