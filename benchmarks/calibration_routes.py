"""Benchmark: the paper's calibration by both routes, side by side (simulations, wall time, verified error).

    python benchmarks/calibration_routes.py [--workers 2] [--seeds 0 1 2 3 4] [--out DIR] [--no-doe] [--json]

The bar (issue 11): on the paper's problem (``workbench calibrate --example paper``: nine factors, the
paper's ranges, 11.78 N under the ``sampled`` model, the gapped pot at the card's particle radius) the
surrogate route (``--method surrogate``) verifies within 1 % (mean of the three verification packings)
using at most 15 simulations in all, verification runs included, where the DOE route (bracket,
Plackett-Burman, equal-step path, Box-Behnken, desirability, verification, refinement) takes 38 or
more. The DOE route runs once with the plan's seed; the surrogate route runs once per plan seed in
``--seeds`` (each seed is a different Latin hypercube start, different packings of its runs and
different verification packings), and the worst of them is reported. Every run uses ``--workers``
worker processes (default 2, the project machine's cores), and the machine's load average before
and after is printed, since the machine is shared.

With ``--out DIR`` the runs keep their checkpoints in ``DIR/<route>-<seed>`` and a rerun resumes
them (the wall times are then those of the resumed runs). Prints a markdown table (``--json``: the
figures as JSON).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

SIMULATION_BAR = 15
ERROR_BAR_PCT = 1.0


def run_route(method: str, seed: int, workers: int, out: Path, progress: bool,
              budget: int | None = None) -> dict:
    """One calibration of the paper's plan by ``method`` with plan seed ``seed``: its figures."""
    from materials import Library
    from workbench.calibration.plan import example_path, load_plan, parse_plan
    from workbench.calibration.runner import run_calibration

    data = load_plan(example_path("paper"), method=method).model_dump(mode="json")
    data["seed"] = seed
    if budget is not None:
        data["stages"]["surrogate"]["max_simulations"] = budget
    plan = parse_plan(data)
    t0 = time.perf_counter()
    summary = run_calibration(plan, out, library=Library(out / "library"), workers=workers, progress=progress)
    wall = time.perf_counter() - t0
    ver = summary.get("verification") or {}
    row = {
        "route": method,
        "seed": seed,
        "simulations": summary["simulations"],
        "wall_s": wall,
        "verified_error_pct": ver.get("mean_relative_error_pct"),
        "verification_runs_error_pct": ver.get("relative_error_pct"),
        "passed": bool(ver.get("passed")),
        "verifications": ver.get("verifications", 1 + int(bool(ver.get("refined")))),
        "card": (summary.get("card") or {}).get("ref"),
        "message": summary.get("message"),
    }
    sur = summary["stages"].get("surrogate")
    if sur is not None and "length_scales" in sur:
        row["length_scales"] = sur["length_scales"]
        row["noise_sd_N"] = sur["model"]["noise_sd_N"]
        row["predicted_N"] = [v["predicted_N"] for v in sur["verifications"]]
        row["solution_set_count"] = sur["solution_set"]["sample_count"]
    return row


def table(rows: list[dict]) -> str:
    lines = [
        "| route | plan seed | simulations | wall s | verified error % (mean of 3) | runs % | passed |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        err = r["verified_error_pct"]
        runs = ", ".join(f"{e:+.2f}" for e in r["verification_runs_error_pct"] or [])
        lines.append(
            f"| {r['route']} | {r['seed']} | {r['simulations']} | {r['wall_s']:.0f} | "
            f"{'n/a' if err is None else f'{err:+.3f}'} | {runs} | {'yes' if r['passed'] else 'no'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4],
                    help="plan seeds of the surrogate route")
    ap.add_argument("--no-doe", action="store_true", help="skip the DOE route")
    ap.add_argument("--max-simulations", type=int, default=None,
                    help="the surrogate's budget instead of the plan's 15 (with --out: goes on after a miss)")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here (a rerun resumes them)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from workbench.devices import quiet_warp

    quiet_warp()
    load_before = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory(prefix="calib-routes-") as tmp:
        root = args.out or Path(tmp)
        if not args.no_doe:
            rows.append(run_route("doe", 0, args.workers, root / "doe-0", not args.json))
        for seed in args.seeds:
            rows.append(run_route("surrogate", seed, args.workers, root / f"surrogate-{seed}", not args.json,
                                  args.max_simulations))
    load_after = os.getloadavg()
    sur = [r for r in rows if r["route"] == "surrogate"]
    worst = max(sur, key=lambda r: (not r["passed"], abs(r["verified_error_pct"] or float("inf")),
                                    r["simulations"])) if sur else None
    figures = {
        "rows": rows,
        "worst_surrogate": worst,
        "bar": {"simulations": SIMULATION_BAR, "error_pct": ERROR_BAR_PCT},
        "surrogate_all_within_bar": bool(sur) and all(r["passed"] and r["simulations"] <= SIMULATION_BAR
                                                      for r in sur),
        "load_average_before": load_before,
        "load_average_after": load_after,
        "cpu_count": os.cpu_count(),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        print(table(rows))
        if worst is not None:
            verdict = "passed" if worst["passed"] else "missed"
            print(f"\nworst surrogate start: plan seed {worst['seed']}, {worst['simulations']} simulations, "
                  f"verified error {worst['verified_error_pct']:+.3f} % ({verdict}; bar: <= {SIMULATION_BAR} "
                  f"simulations within {ERROR_BAR_PCT:g} %)")
        print(f"load average (1, 5, 15 min) before {tuple(round(v, 1) for v in load_before)}, after "
              f"{tuple(round(v, 1) for v in load_after)}, on {os.cpu_count()} cores")
        for r in rows:
            if r["message"]:
                print(f"{r['route']} seed {r['seed']}: {r['message']}")
    return 0 if figures["surrogate_all_within_bar"] else 1


if __name__ == "__main__":
    sys.exit(main())
