"""Time `workbench impact example --calibration DIR --card-samples N` against the plain example.

    python benchmarks/impact_card_samples.py --calibration DIR [--samples 3] [--workers 2] [--keep DIR]

DIR is a `workbench calibrate` output folder whose card has a solution set (e.g. `workbench calibrate
--example paper --out DIR`). Both commands run as a user types them, in fresh processes, wall clock
from start to exit (conditions on the executors' local pool, the worst case re-run with a Rerun
recording, tables, plots). The baseline, measured in the same run, is the plain example (the card
itself, 24 conditions): the ratio card samples / plain shows what N cards cost (N x the conditions,
the same fixed costs). The bar (issue 11): under 15 minutes on the project's 2-core machine with N = 3.
The figures depend on what else runs on the machine, so the load average is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BAR_S = 15 * 60.0


def _workbench() -> str:
    exe = Path(sys.executable).with_name("workbench")
    return str(exe) if exe.exists() else (shutil.which("workbench") or "workbench")


def timed(args: list[str]) -> tuple[float, dict]:
    """Wall seconds of `workbench impact example ARGS --json` and its JSON output."""
    cmd = [_workbench(), "impact", "example", *args, "--json"]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return wall, json.loads(done.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibration", type=Path, required=True, help="workbench calibrate output folder")
    ap.add_argument("--samples", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", type=Path, default=None, help="keep the outputs here (default: a temp dir)")
    args = ap.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="impact-card-samples-"))
    common = ["--workers", str(args.workers)]
    load0 = os.getloadavg()
    plain_s, plain = timed([*common, "--out", str(root / "plain")])
    sampled_s, sampled = timed(
        [*common, "--out", str(root / "samples"), "--calibration", str(args.calibration),
         "--card-samples", str(args.samples)]
    )
    load1 = os.getloadavg()
    print(f"load average before {load0[0]:.2f}, after {load1[0]:.2f} (1 min) on {os.cpu_count()} cores")
    print(f"plain example:      {plain_s:7.1f} s wall, {len(plain['rows'])} conditions")
    print(
        f"--card-samples {args.samples}:   {sampled_s:7.1f} s wall, {len(sampled['rows'])} conditions "
        f"(ratio {sampled_s / plain_s:.2f} to the plain example; bar {BAR_S:.0f} s: "
        f"{'met' if sampled_s <= BAR_S else 'MISSED'})"
    )
    print(f"cards: {', '.join(s['ref'] + ' ' + s['content_hash'][:12] for s in sampled['card_samples'])}")
    pairs = sampled["ranking_pairs"]
    if pairs:
        print(
            f"ranking confidence {sampled['ranking_confidence']:.2f}: {pairs['first']} beats "
            f"{pairs['second']} by {pairs['metric']} in {pairs['wins']} of {pairs['pairs']} realisations"
        )
    q = sampled["interval"]["quantiles"]
    print(f"per part, mean [{q[0]:g}, {q[1]:g} quantiles] of {sampled['rank_by']}:")
    for part, entry in sampled["parts"].items():
        u = entry["uncertainty"][sampled["rank_by"]]
        print(f"  {part:12s} {u['mean']:.4g} [{u['low']:.4g}, {u['high']:.4g}] over "
              f"{entry['realisations']} realisations ({entry['runs']} runs)")
    if args.keep is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
