"""Pot-drop benchmark: the paper's bonded pot (frustum 50/22/50 mm, simple-cubic lattice of touching spheres
bonded to their touching neighbours, density scaled to 19.75 g, calibrated card) hitting a steel plate at
2.62 m/s from 0.1 mm above it, 20 ms, time step 10 % of the Rayleigh step, on one CPU core.

    python benchmarks/pot_drop.py [--radii 1.5 1.0 0.75] [--duration 0.02] [--no-lammps] [--profile]
    python benchmarks/pot_drop.py --whole-process [--radii 1.0] [--duration 0.02] [--no-lammps]

Prints particles, bonds, steps, particle-steps per second and the peak plate force (max over every step) for
each particle radius; where ``lammps`` imports, runs the same particles and bonds in LAMMPS
(``benchmarks/lammps_reference.py``) and prints its figures and the ratios. Rates are given from wall-clock
time (the official figure) and from process CPU time (robust when other jobs share the cores); each code
runs ``--repeat`` times, interleaved, and its best run counts. ``--profile`` prints the CPU time per step of
each engine phase.

``--whole-process`` times what a user waits for: it writes the pot as a scene spec in three forms (per-object
JSON entries, JSON columns, JSON columns referring to an .npz file), runs ``workbench run SPEC --out R.h5``
as a subprocess on each, and runs the LAMMPS reference as a subprocess too (this script with
``--lammps-child``), so start-up, set-up, the run and writing the results all count. It first times the
start-up: a run of one step of each form, ``--startup-runs`` times, reporting ``startup_s`` (the run's own
figure: process start to its first step, warm kernel and bytecode caches) and the whole one-step process.
Then the whole drops: wall and CPU seconds of each process, whole-process particle-steps/s, and the ratios
engine / LAMMPS (whole process, and the loops alone). The children run with one thread for OpenMP/BLAS and,
unless ``--no-bytecode-cache``, may cache bytecode (``PYTHONDONTWRITEBYTECODE`` unset), as an installed
package does.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

POT_MASS = 19.75e-3  # kg (bulk density 290.2 kg/m^3 x frustum volume 6.807e-5 m^3)
POT = dict(poisson_ratio=0.38, shear_modulus=1.35e6)
STEEL = dict(density=7850.0, poisson_ratio=0.28, shear_modulus=8.2e10)
POT_STEEL = dict(restitution=0.225, static_friction=0.79, rolling_friction=0.35)
POT_POT = dict(restitution=0.325, static_friction=0.89, rolling_friction=0.40)
BOND = dict(
    normal_stiffness=0.85e6,
    shear_stiffness=0.85e6,
    normal_strength=2.25e4,
    shear_strength=2.25e4,
    radius=1.542e-3,
)
SPEED = 2.62  # m/s, sqrt(2 g 0.35 m)
GAP = 1e-4  # m between the lowest sphere and the plate at t = 0


def pot_lattice(radius: float):
    """Positions (n,3) m with the narrow face at z = 0, radii (n,) m, bond pairs (m,2)."""
    from geometry import fill_solid, primitives

    solid = primitives.frustum(top_edge=0.050, bottom_edge=0.022, height=0.050)
    pk = fill_solid(
        solid, particle_radius=radius, packing="simple_cubic", contact_radius=1.05 * radius, seed=0
    )
    return np.asarray(pk.positions, float), np.asarray(pk.radii, float), np.asarray(pk.bond_pairs, np.int64)


def build_pot(radius: float, device: str = "cpu", rolling: str = "edem"):
    from workbench.engine import EngineOptions, SceneBuilder

    pos, rad, pairs = pot_lattice(radius)
    pos = pos - [0.0, 0.0, pos[:, 2].min() - rad.min() - GAP]
    density = POT_MASS / float(np.sum(4.0 / 3.0 * np.pi * rad**3))
    b = SceneBuilder(gravity=(0.0, 0.0, -9.81))
    pot = b.add_material("pot", density=density, **POT)
    steel = b.add_material("steel", **STEEL)
    b.set_interaction(pot, steel, **POT_STEEL)
    b.set_interaction(pot, pot, **POT_POT)
    b.add_spheres(pos, rad, pot, velocity=np.tile([0.0, 0.0, -SPEED], (len(pos), 1)))
    b.add_bonds(pairs, **BOND)
    b.add_plane_wall("plate", steel, point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
    probe = b.finalize(device=device, options=EngineOptions(rolling=rolling))
    dt = 0.1 * probe.rayleigh_time_step
    model = b.finalize(device=device, options=EngineOptions(time_step=dt, rolling=rolling))
    return model, dict(positions=pos, radii=rad, bond_pairs=pairs, density=density, time_step=dt)


class _PeakForce:
    """Observer: the largest |plate force| over every step (from the per-interval peaks)."""

    def __init__(self):
        self.peak = 0.0

    def on_output(self, frame):
        self.peak = max(self.peak, float(frame.wall_peak_force[0]))


def run_engine(radius: float, duration: float, device: str = "cpu"):
    """One timed pot drop; returns its figures (rate from wall-clock time, and from process CPU time)."""
    import warp as wp

    from workbench.engine import Simulation

    model, scene = build_pot(radius, device)
    Simulation(model).step(1)  # compile and warm up outside the timing
    sim = Simulation(model)
    obs = _PeakForce()
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(duration, output_interval=duration / 20, observers=[obs])
    wp.synchronize_device(device)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    steps = sim.step_count
    return dict(
        particles=model.particle_count,
        bonds=model.bond_count,
        steps=steps,
        seconds=elapsed,
        rate=model.particle_count * steps / elapsed,
        cpu_rate=model.particle_count * steps / cpu,
        peak=obs.peak,
        rebuilds=sim.rebuild_count,
        broken=int((~sim.frame().bond_intact).sum()),
        scene=scene,
        model=model,
    )


def profile(model, duration: float):
    """Process CPU seconds per step in each phase of a whole run (the step loop of ``Simulation._step``
    unrolled with a timer around every launch)."""
    from workbench.engine import Simulation

    sim = Simulation(model)
    phases = {}
    clock = time.process_time

    def timed(name, fn):
        t = clock()
        fn()
        phases[name] = phases.get(name, 0.0) + clock() - t

    steps = int(round(duration / sim.time_step))
    for _ in range(steps):
        timed("sphere contacts", sim._cmd_pairs.launch)
        if sim._cmd_bonds is not None:
            timed("bonds", sim._cmd_bonds.launch)
        timed("plane walls + integrate", sim._cmd_integrate.launch)
        timed("wall sums", sim._cmd_walls.launch)
        sim.step_count += 1
        if sim._needs_rebuild():
            timed("neighbour rebuild", sim._rebuild)
    return {k: v / steps for k, v in phases.items()}, sim.rebuild_count


# ------------------------------------------------------------------------------------ whole processes

FORMS = ("per-object JSON", "JSON columns", "columns in .npz")


def pot_specs(radius: float, duration: float, folder: Path) -> dict:
    """Write the benchmark pot (as `build_pot`) as scene specs in every form of FORMS (for `duration` s,
    20 outputs, the time step fixed to build_pot's), plus its arrays for the LAMMPS child. Returns
    {"specs": {form: path}, "arrays": path, "particles", "bonds", "time_step", "density"}."""
    _, sc = build_pot(radius)
    pos, rad, pairs, density, dt = (
        sc[k] for k in ("positions", "radii", "bond_pairs", "density", "time_step")
    )
    head = {
        "simulation": {"duration": duration, "time_step": dt, "output_interval": duration / 20},
        "materials": {"pot": {"density": density, **POT}, "steel": STEEL},
        "interactions": [
            {"materials": ["pot", "steel"], **POT_STEEL},
            {"materials": ["pot", "pot"], **POT_POT},
        ],
        "walls": [
            {"kind": "plane", "name": "plate", "material": "steel", "point": [0, 0, 0], "normal": [0, 0, 1]}
        ],
    }
    velocity = [0.0, 0.0, -SPEED]
    objects = dict(head)
    objects["spheres"] = [
        {"material": "pot", "radius": r, "position": p, "velocity": velocity}
        for p, r in zip(pos.tolist(), rad.tolist(), strict=True)
    ]
    objects["bonds"] = [{"spheres": p, **BOND} for p in pairs.tolist()]
    inline = dict(head)
    inline["spheres"] = {
        "material": "pot",
        "radius": rad.tolist(),
        "position": pos.tolist(),
        "velocity": velocity,
    }
    inline["bonds"] = {"pairs": pairs.tolist(), **BOND}
    arrays = folder / "pot.npz"
    np.savez(arrays, **{"spheres/position": pos, "spheres/radius": rad, "bonds/pairs": pairs})
    npz = dict(head)
    npz["spheres"] = {"file": arrays.name, "material": "pot", "velocity": velocity}
    npz["bonds"] = {"file": arrays.name, **BOND}
    specs = {}
    for form, data in zip(FORMS, (objects, inline, npz), strict=True):
        specs[form] = folder / f"pot_{len(specs)}.json"
        specs[form].write_text(json.dumps(data))
    return dict(
        specs=specs, arrays=arrays, particles=len(rad), bonds=len(pairs), time_step=dt, density=density
    )


def _child_env(bytecode_cache: bool) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    if bytecode_cache:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _timed(cmd: list[str], env: dict) -> dict:
    """Run a process to its end: wall s (spawn to exit), CPU s (user + system of it and its children) and
    the JSON object it printed last on stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])}... exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    text = proc.stdout
    return dict(wall=wall, cpu=cpu, out=json.loads(text[text.index("{") :]))


def _workbench_cmd(spec: Path, out: Path) -> list[str]:
    """`workbench run SPEC --out OUT --json`, by the console script next to this Python where there is one."""
    script = Path(sys.executable).with_name("workbench")
    head = (
        [str(script)]
        if script.is_file()
        else [sys.executable, "-c", "from workbench.cli.main import main; main()"]
    )
    return [*head, "run", str(spec), "--out", str(out), "--json"]


def _one_step_spec(spec: Path, time_step: float) -> Path:
    """The same spec, run for one step (one output interval)."""
    data = json.loads(spec.read_text())
    data["simulation"].update(duration=time_step, output_interval=time_step)
    path = spec.with_name(spec.stem + "_1step.json")
    path.write_text(json.dumps(data))
    return path


def _best(old: dict | None, new: dict | None, key) -> dict | None:
    if new is None:
        return old
    return new if old is None or key(new) < key(old) else old


def _try(cmd: list[str], env: dict) -> dict | None:
    """`_timed`, or None (with the reason printed) when the process fails, e.g. a form this version of
    `workbench run` refuses."""
    try:
        return _timed(cmd, env)
    except RuntimeError as exc:
        print(f"    failed: {str(exc).splitlines()[-1][:200]}", flush=True)
        return None


def _lammps_cmd(pot: dict, duration: float) -> list[str]:
    return [
        sys.executable,
        str(Path(__file__).resolve()),
        "--lammps-child",
        str(pot["arrays"]),
        "--duration",
        repr(duration),
        "--time-step",
        repr(pot["time_step"]),
        "--density",
        repr(pot["density"]),
    ]


def _figures(res: dict) -> dict:
    """Steps, loop s, start-up s (None where the process does not say) and peak N of a child's output."""
    o = res["out"]
    if "steps" in o:  # the LAMMPS child
        return dict(
            steps=o["steps"],
            loop=o["loop_seconds"],
            start=res["wall"] - o["loop_seconds"],
            peak=o["peak_plate_force"],
        )
    return dict(
        steps=o["step_count"],
        loop=o["wall_time_s"],
        start=o.get("startup_s"),
        peak=o["walls"]["plate"]["peak_force_N"],
    )


def whole_process(args, lammps) -> None:
    """Start-up of each spec form (one-step runs), then whole drops of each form and of LAMMPS."""
    env = _child_env(not args.no_bytecode_cache)
    cache = "warm bytecode cache" if not args.no_bytecode_cache else "PYTHONDONTWRITEBYTECODE as set"
    print(f"whole processes, {cache}, one thread each; load average {os.getloadavg()[0]:.2f}", flush=True)
    for r_mm in args.radii:
        with tempfile.TemporaryDirectory(prefix="pot_drop_") as tmp:
            folder = Path(tmp)
            pot = pot_specs(r_mm * 1e-3, args.duration, folder)
            n = pot["particles"]
            print(f"R = {r_mm:g} mm: {n} particles, {pot['bonds']} bonds, dt {pot['time_step']:.4g} s")
            # start-up: one-step runs; the first of each form warms the kernel and bytecode caches
            one = {form: _one_step_spec(spec, pot["time_step"]) for form, spec in pot["specs"].items()}
            for form in FORMS:
                _try(_workbench_cmd(one[form], folder / "warm.h5"), env)
            best: dict[str, dict | None] = dict.fromkeys(FORMS)
            for _ in range(max(1, args.startup_runs)):
                for form in FORMS:
                    res = _try(_workbench_cmd(one[form], folder / "one.h5"), env)
                    best[form] = _best(best[form], res, lambda r: r["wall"])
            print(
                f"  {'one step':<22} {'startup_s':>9} {'cpu s':>6} {'process s':>9} {'cpu s':>6}   "
                "(best of the runs; startup_s: process start to the first step)"
            )
            for form, res in best.items():
                if res is None:
                    print(f"  {form:<22} {'refused':>9}")
                    continue
                o = res["out"]
                start = (
                    f"{o['startup_s']:9.3f} {o['startup_cpu_s']:6.3f}"
                    if "startup_s" in o
                    else f"{'-':>9} {'-':>6}"
                )
                print(f"  {form:<22} {start} {res['wall']:9.3f} {res['cpu']:6.3f}", flush=True)
            # whole drops, interleaved; the quickest of --repeat counts
            runs: dict[str, dict | None] = dict.fromkeys((*FORMS, "LAMMPS 1 rank"))
            for _ in range(max(1, args.repeat)):
                for form in FORMS:
                    res = _try(_workbench_cmd(pot["specs"][form], folder / "drop.h5"), env)
                    runs[form] = _best(runs[form], res, lambda r: r["wall"])
                if lammps:
                    res = _try(_lammps_cmd(pot, args.duration), env)
                    runs["LAMMPS 1 rank"] = _best(runs["LAMMPS 1 rank"], res, lambda r: r["wall"])
            lm = runs["LAMMPS 1 rank"]
            head = f"  {'whole drop':<22} {'process s':>9} {'cpu s':>6} {'loop s':>7} {'start s':>7}"
            head += f" {'Mps/s':>6} {'peak N':>7}"
            if lm:
                head += f" {'x LAMMPS':>8} {'cpu x':>6} {'loop x':>6}"
            print(head)
            for form, res in runs.items():
                if res is None:
                    continue
                f = _figures(res)
                start = f"{f['start']:7.2f}" if f["start"] is not None else f"{'-':>7}"
                line = (
                    f"  {form:<22} {res['wall']:9.2f} {res['cpu']:6.2f} {f['loop']:7.2f} {start} "
                    f"{n * f['steps'] / res['wall'] / 1e6:6.3f} {f['peak']:7.3f}"
                )
                if lm:
                    line += (
                        f" {lm['wall'] / res['wall']:8.2f} {lm['cpu'] / res['cpu']:6.2f} "
                        f"{_figures(lm)['loop'] / f['loop']:6.2f}"
                    )
                print(line, flush=True)
            if lm:
                print(
                    "  x LAMMPS: LAMMPS process s / this process s (the ratio of whole-process "
                    "particle-steps/s, same particles and steps); cpu x: the same in CPU s; loop x: the "
                    "run loops alone (workbench: Simulation.run with its outputs; LAMMPS: Loop time)"
                )


def lammps_child(args) -> None:
    """Run the pot of an .npz (spheres/position, spheres/radius, bonds/pairs) in LAMMPS, print its figures."""
    import lammps_reference as lammps

    with np.load(args.lammps_child) as z:
        pos, rad, pairs = z["spheres/position"], z["spheres/radius"], z["bonds/pairs"]
    res = lammps.run_lammps_pot(
        pos,
        rad,
        pairs,
        particle_density=args.density,
        velocity=(0.0, 0.0, -SPEED),
        time_step=args.time_step,
        duration=args.duration,
        output_every=args.duration / 20,
    )
    keys = ("particle_count", "bond_count", "steps", "loop_seconds", "setup_seconds", "peak_plate_force")
    print(json.dumps({k: res[k] for k in keys}))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--radii", type=float, nargs="+", default=[1.5, 1.0, 0.75], help="particle radii, mm")
    ap.add_argument("--duration", type=float, default=0.02, help="simulated time, s")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeat", type=int, default=2, help="interleaved runs of each code; the best counts")
    ap.add_argument("--no-lammps", action="store_true")
    ap.add_argument("--profile", action="store_true", help="CPU time per step of each engine phase")
    ap.add_argument(
        "--whole-process",
        action="store_true",
        help="time `workbench run` and the LAMMPS reference as whole processes (start-up included)",
    )
    ap.add_argument("--startup-runs", type=int, default=3, help="one-step runs per form (--whole-process)")
    ap.add_argument(
        "--no-bytecode-cache", action="store_true", help="keep PYTHONDONTWRITEBYTECODE for the children"
    )
    ap.add_argument("--lammps-child", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--time-step", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--density", type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.lammps_child is not None:
        lammps_child(args)
        return
    import warp as wp

    wp.config.quiet = True
    lammps = None
    if not args.no_lammps:
        try:
            import lammps_reference as lammps

            if not lammps.lammps_available():
                lammps = None
        except ImportError:
            lammps = None
    if args.whole_process:
        whole_process(args, lammps)
        return
    head = f"{'R mm':>5} {'particles':>9} {'bonds':>6} {'steps':>6} {'warp Mps/s':>10} {'cpu Mps/s':>9}"
    head += f" {'peak N':>8} {'rebuilds':>8} {'broken':>6}"
    if lammps:
        head += (
            f" {'lammps Mps/s':>12} {'cpu Mps/s':>9} {'peak N':>8} {'speed x':>7} {'cpu x':>6} {'force %':>7}"
        )
    print(head, flush=True)
    for r_mm in args.radii:
        best, best_lm = None, None
        for _ in range(max(1, args.repeat)):
            res = run_engine(r_mm * 1e-3, args.duration, args.device)
            if best is None or res["rate"] > best["rate"]:
                best = res
            if lammps:
                sc = res["scene"]
                c0 = time.process_time()
                lm = lammps.run_lammps_pot(
                    sc["positions"],
                    sc["radii"],
                    sc["bond_pairs"],
                    particle_density=sc["density"],
                    velocity=(0.0, 0.0, -SPEED),
                    time_step=sc["time_step"],
                    duration=args.duration,
                )
                # LAMMPS runs in this process: its CPU time, the set-up share removed pro rata
                cpu = (
                    (time.process_time() - c0)
                    * lm["loop_seconds"]
                    / (lm["loop_seconds"] + lm["setup_seconds"])
                )
                lm["cpu_rate"] = lm["particle_count"] * lm["steps"] / cpu
                if best_lm is None or lm["particle_steps_per_second"] > best_lm["particle_steps_per_second"]:
                    best_lm = lm
        res = best
        line = (
            f"{r_mm:5.2f} {res['particles']:9d} {res['bonds']:6d} {res['steps']:6d} "
            f"{res['rate'] / 1e6:10.3f} {res['cpu_rate'] / 1e6:9.3f} {res['peak']:8.3f} {res['rebuilds']:8d} "
            f"{res['broken']:6d}"
        )
        if lammps:
            lm = best_lm
            line += (
                f" {lm['particle_steps_per_second'] / 1e6:12.3f} {lm['cpu_rate'] / 1e6:9.3f} "
                f"{lm['peak_plate_force']:8.3f} {res['rate'] / lm['particle_steps_per_second']:7.2f} "
                f"{res['cpu_rate'] / lm['cpu_rate']:6.2f} "
                f"{100 * (res['peak'] / lm['peak_plate_force'] - 1):7.1f}"
            )
        print(line, flush=True)
        if args.profile:
            phases, rebuilds = profile(res["model"], args.duration)
            total = sum(phases.values())
            print(
                f"      CPU time per step {total * 1e6:.0f} us: "
                + ", ".join(f"{k} {v * 1e6:.0f} us ({100 * v / total:.0f} %)" for k, v in phases.items())
                + f"; {rebuilds} rebuilds",
                flush=True,
            )


if __name__ == "__main__":
    main()
