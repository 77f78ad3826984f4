"""Start-up benchmark: `workbench run` of a two-sphere scene for two steps against Warp's own import and
init, as whole processes side by side.

    python benchmarks/startup.py [--repeat 11] [--bar 0.25] [--profile]

Writes `workbench/examples/scenes/two_spheres.toml` with a fixed time step of 50 us and a duration of two
steps (one output at the end) to a temporary folder, then runs, interleaved (the order alternates each
round), `python -c "import warp; warp.init()"` and `workbench run SPEC --out R.h5 --json`, `--repeat`
times each. Prints the median wall seconds of each (process start to exit, as a user waits), the
difference and whether it is within `--bar` s, and the median of the run's own `startup_s` (process start
to its first step) and CPU seconds. `--profile` also prints one `--profile-start` breakdown. Both children
get the same environment (one OpenMP/BLAS thread; bytecode caching as an installed package has it).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "workbench" / "examples" / "scenes" / "two_spheres.toml"
TIME_STEP = 5e-5  # s (the scene's automatic step is 5.37e-5 s)


def two_step_spec(folder: Path) -> Path:
    """The two-sphere scene with time_step TIME_STEP and a duration of two steps."""
    lines = []
    for line in SCENE.read_text().splitlines():
        key = line.split("=", 1)[0].strip()
        if key == "duration":
            line = f"duration = {2 * TIME_STEP!r}\ntime_step = {TIME_STEP!r}"
        elif key == "output_interval":
            line = f"output_interval = {2 * TIME_STEP!r}"
        lines.append(line)
    spec = folder / "two_steps.toml"
    spec.write_text("\n".join(lines) + "\n")
    return spec


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """Run ``cmd``; wall seconds, the child's CPU seconds and its stdout. Raises on failure."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=11, help="runs of each process (default 11)")
    ap.add_argument("--bar", type=float, default=0.25, help="allowed difference of the medians, s")
    ap.add_argument("--profile", action="store_true", help="print one --profile-start breakdown")
    args = ap.parse_args(argv)
    workbench = shutil.which("workbench") or str(Path(sys.executable).with_name("workbench"))
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    warp_cmd = [sys.executable, "-c", "import warp; warp.init()"]
    with tempfile.TemporaryDirectory(prefix="startup-") as tmp:
        spec = two_step_spec(Path(tmp))
        run_cmd = [workbench, "run", str(spec), "--out", str(Path(tmp) / "r.h5"), "--json"]
        # warm the kernel and bytecode caches (not counted)
        timed(warp_cmd, env)
        summary = json.loads(timed(run_cmd, env)[2])
        if summary["step_count"] != 2:
            raise RuntimeError(f"the run made {summary['step_count']} steps, expected 2")
        walls: dict[str, list[float]] = {"warp": [], "run": []}
        cpus: dict[str, list[float]] = {"warp": [], "run": []}
        first_step, first_cpu = [], []
        for k in range(args.repeat):
            order = ("warp", "run") if k % 2 == 0 else ("run", "warp")
            for name in order:
                wall, cpu, out = timed(warp_cmd if name == "warp" else run_cmd, env)
                walls[name].append(wall)
                cpus[name].append(cpu)
                if name == "run":
                    s = json.loads(out)
                    first_step.append(s["startup_s"])
                    first_cpu.append(s["startup_cpu_s"])
        if args.profile:
            proc = subprocess.run([*run_cmd[:-1], "--profile-start"], env=env, capture_output=True, text=True)
            print("\n".join(line for line in proc.stderr.splitlines() if line.startswith(("start-up", "  "))))
    med = {name: statistics.median(v) for name, v in walls.items()}
    med_cpu = {name: statistics.median(v) for name, v in cpus.items()}
    diff = med["run"] - med["warp"]
    load = os.getloadavg()[0]
    print(f"{args.repeat} runs each, interleaved; load average {load:.2f}; wall s (CPU s), medians:")
    print(f"  python -c 'import warp; warp.init()'   {med['warp']:.3f} ({med_cpu['warp']:.3f})")
    print(f"  workbench run, two spheres, 2 steps     {med['run']:.3f} ({med_cpu['run']:.3f})")
    print(
        f"    its first step after process start    {statistics.median(first_step):.3f}"
        f" ({statistics.median(first_cpu):.3f})"
    )
    verdict = "within" if diff <= args.bar else "ABOVE"
    print(
        f"  difference {diff:+.3f} s wall ({med_cpu['run'] - med_cpu['warp']:+.3f} s CPU): "
        f"{verdict} the {args.bar:g} s bar"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
