"""`workbench run SPEC --out RESULT.h5`: run any scene spec and write its HDF5 result (and a Rerun
recording with --rrd). Bad input exits with status 2, a failed run with 1, an interrupted one with 130;
in every such case no result file is left under the requested name."""

from __future__ import annotations

import json
import signal
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import click
import numpy as np

from workbench.cli.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_RUN_FAILED, fail
from workbench.cli.startup import CLOCK_ORIGIN, StartProfile
from workbench.devices import check_device
from workbench.progress import SimulationProgress

#: the progress bar appears once a run has taken this long (s of wall time)
PROGRESS_AFTER_S = 2.0


class _Fail(Exception):
    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


class Progress(SimulationProgress):
    """The engine progress display (:class:`workbench.progress.SimulationProgress`), shown only when
    ``enabled`` and once the run has lasted PROGRESS_AFTER_S."""

    def __init__(self, enabled: bool, console: Any = None):
        super().__init__("simulating", delay=PROGRESS_AFTER_S, console=console)
        self.enabled = enabled

    def __call__(self, sim_time: float, duration: float, steps_per_second: float) -> None:
        if self.enabled:
            super().__call__(sim_time, duration, steps_per_second)

    def stop(self) -> None:
        self.close()


class Summary:
    """Observer collecting the numbers printed at the end: per-wall peak force and final impulse, bonds."""

    def __init__(self) -> None:
        self.peak: dict[str, float] = {}
        self.peak_time: dict[str, float] = {}
        self.last: Any = None
        self.outputs = 0


    def on_output(self, frame: Any) -> None:
        self.outputs += 1
        self.last = frame
        for name, peak in zip(frame.wall_names, np.asarray(frame.wall_peak_force), strict=True):
            if peak > self.peak.get(name, -1.0):
                self.peak[name], self.peak_time[name] = float(peak), float(frame.time)


    def walls(self) -> dict[str, dict[str, Any]]:
        if self.last is None:
            return {}
        impulse = np.asarray(self.last.wall_impulse)
        return {
            name: {
                "peak_force_N": self.peak.get(name, 0.0),
                "peak_time_s": self.peak_time.get(name, 0.0),
                "impulse_Ns": [float(v) for v in impulse[i]],
            }
            for i, name in enumerate(self.last.wall_names)
        }


@contextmanager
def _sigterm_as_interrupt():
    """Let SIGTERM unwind like Ctrl-C, so the temporary files are removed."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _check_paths(out: Path, rrd: Path | None) -> None:
    for option, path in (("--out", out), ("--rrd", rrd)):
        if path is None:
            continue
        if path.is_dir():
            raise _Fail(EXIT_BAD_INPUT, f"{option} {path}: is a folder; give a file name")
        if not path.parent.is_dir():
            raise _Fail(EXIT_BAD_INPUT, f"{option} {path}: folder {path.parent} does not exist")
    if out.suffix.lower() not in (".h5", ".hdf5"):
        raise _Fail(EXIT_BAD_INPUT, f"--out {out}: the result file name must end in .h5 or .hdf5")
    if rrd is not None and rrd.suffix.lower() != ".rrd":
        raise _Fail(EXIT_BAD_INPUT, f"--rrd {rrd}: the recording file name must end in .rrd")


def execute(
    spec_path: Path,
    out: Path | None,
    device: str | None = None,
    rrd: Path | None = None,
    library: Path | None = None,
    progress: bool = True,
    check: bool = False,
    profile: StartProfile | None = None,
    full: bool = False,
) -> dict[str, Any]:
    """Run a spec file to a result file; returns the summary (`startup_s`: s from process start to the
    first step). With `check`, stop after building the model and return what would run. `profile`
    collects the start-up phases. `full`: particle series float64 as computed (default: float32 to the
    precision `workbench.results` states) and every output in the recording. Raises _Fail with the
    exit code."""
    profile = profile or StartProfile()
    profile.hold_gc()
    try:
        return _execute(spec_path, out, device, rrd, library, progress, check, profile, full)
    finally:
        profile.release_gc()


def _execute(spec_path, out, device, rrd, library, progress, check, profile, full=False) -> dict[str, Any]:
    if out is None and not check:
        raise _Fail(EXIT_BAD_INPUT, "--out: required (the result file, .h5), unless --check is given")
    if out is not None:
        _check_paths(out, rrd)
    from workbench.scene import SpecError, build_resolved, load_spec, resolve_scene

    try:
        spec = load_spec(spec_path)
    except SpecError as exc:
        raise _Fail(EXIT_BAD_INPUT, str(exc)) from None
    profile.mark("read and check the spec")
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # keep stdout for the summary (and --json parseable)
    profile.mark("import warp")
    where = "--device" if device else f"{spec_path}: simulation.device"
    device = device or spec.simulation.device
    try:
        check_device(device)
    except ValueError as exc:
        raise _Fail(EXIT_BAD_INPUT, f"{where}: {exc}") from None
    try:
        wp.get_device(device)
    except (RuntimeError, ValueError):
        found = ", ".join(d.alias for d in wp.get_devices())
        raise _Fail(
            EXIT_BAD_INPUT, f"{where}: device {device!r} is not available here (Warp sees: {found})"
        ) from None
    profile.mark("start warp")
    lib = None
    if library is not None:
        from materials import Library

        lib = Library(user_dir=library)
    try:
        scene = resolve_scene(spec, library=lib)
        profile.mark("resolve (cards, packings, meshes)")
        model, prov = build_resolved(scene, device=device)
        profile.mark("build the engine model")
    except SpecError as exc:
        raise _Fail(EXIT_BAD_INPUT, str(SpecError(exc.problems, str(spec_path)))) from None
    except (ValueError, TypeError) as exc:  # the engine refusing the built scene
        raise _Fail(EXIT_BAD_INPUT, f"{spec_path}: the engine refused the scene: {exc}") from None
    if check:
        return _plan(scene, model, prov)
    return _simulate(scene, model, prov, out, rrd, progress, profile, full)


def _plan(scene: Any, model: Any, prov: Any) -> dict[str, Any]:
    """What a run of the built scene would do (for --check)."""
    settings = scene.spec.simulation
    dt = float(model.time_step)
    return {
        "check": True,
        "particle_count": int(len(np.asarray(model.particle_radius))),
        "bond_count": int(len(np.asarray(model.bond_pairs))),
        "wall_names": list(model.wall_names),
        "time_step_s": dt,
        "time_step_source": str(getattr(model, "time_step_source", "")),
        "step_count": int(round(settings.duration / dt)),
        "output_interval_s": settings.output_interval_s,
        "resolved": scene.summary(),
        "cards": prov.card_hashes(),
        "notes": list(prov.notes),
    }


def _print_plan(p: dict[str, Any]) -> None:
    click.echo(
        f"scene is valid: {p['particle_count']} particles, {p['bond_count']} bonds, "
        f"walls {', '.join(p['wall_names']) or 'none'}"
    )
    click.echo(
        f"  time step {p['time_step_s']:.4g} s ({p['time_step_source']}), {p['step_count']} steps, "
        f"output every {p['output_interval_s']:.4g} s"
    )
    for i in p["resolved"]["interactions"]:
        click.echo(
            f"  interaction {i['materials'][0]}-{i['materials'][1]}: e {i['restitution']:g}, "
            f"mu_s {i['static_friction']:g}, mu_r {i['rolling_friction']:g} ({i['source']})"
        )
    for ref, digest in p["cards"].items():
        click.echo(f"  card {ref} sha256 {digest[:16]}...")
    for note in p["notes"]:
        click.echo(f"  note: {note}")


class _FirstStep:
    """Observer (the last one): marks the start-up done at the first output, which the first step follows."""

    def __init__(self, profile: StartProfile):
        self.profile = profile
        self.age: float | None = None
        self.cpu: float | None = None

    def on_output(self, frame: Any) -> None:
        if self.age is None:
            self.age = self.profile.mark("first output (t = 0); the first step follows")
            self.cpu = self.profile.cpu
            self.profile.release_gc()


def _simulate(
    scene: Any,
    model: Any,
    prov: Any,
    out: Path,
    rrd: Path | None,
    show: bool,
    profile: StartProfile,
    full: bool = False,
) -> dict[str, Any]:
    from workbench.engine import Simulation, SimulationUnstable
    from workbench.results import ResultWriter

    profile.mark("import the engine and result writer")
    sim = Simulation(model)
    profile.mark("simulation state, neighbour list")
    first_step = _FirstStep(profile)
    summary = Summary()
    bar = Progress(show)
    start = time.perf_counter()
    try:
        with ExitStack() as stack, _sigterm_as_interrupt():
            writer = stack.enter_context(
                ResultWriter(
                    out, model, prov.spec_json(), prov.cards_json(), prov.extra_attrs(), compact=not full
                )
            )
            observers = [writer, summary]
            if rrd is not None:
                observers.append(stack.enter_context(_recorder(rrd, model, scene, full)))
            observers.append(first_step)
            settings = scene.spec.simulation
            # The writers stream every frame to disk; keeping them too would hold all particle states.
            sim.run(
                settings.duration,
                settings.output_interval_s,
                observers=observers,
                progress=bar,
                keep_frames=False,
            )
    except SimulationUnstable as exc:
        raise _Fail(EXIT_RUN_FAILED, f"simulation unstable: {exc}") from None
    except (RuntimeError, ValueError, OSError) as exc:
        raise _Fail(EXIT_RUN_FAILED, f"run failed: {type(exc).__name__}: {exc}") from None
    except KeyboardInterrupt:
        raise _Fail(EXIT_INTERRUPTED, "interrupted: no result file written") from None
    finally:
        bar.stop()
    wall = time.perf_counter() - start
    bond_pairs = np.asarray(model.bond_pairs)
    intact = np.asarray(summary.last.bond_intact) if summary.last is not None else np.zeros(0, bool)
    return {
        "result": str(out),
        "recording": str(rrd) if rrd else None,
        "particle_count": int(len(np.asarray(model.particle_radius))),
        "bond_count": int(len(bond_pairs)),
        "bonds_intact": int(intact.sum()),
        "time_step_s": float(sim.time_step),
        "step_count": int(sim.step_count),
        "simulated_time_s": float(sim.time),
        "output_count": summary.outputs,
        "wall_time_s": wall,
        "startup_s": first_step.age,
        "startup_cpu_s": first_step.cpu,
        "steps_per_second": sim.step_count / wall if wall > 0 else None,
        "walls": summary.walls(),
        "cards": prov.card_hashes(),
        "notes": list(prov.notes),
    }


def _plane_patch(
    point: np.ndarray, normal: np.ndarray, positions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A square piece of a plane wall (for display), centred under the particles, 3x their extent wide
    (at least 0.1 m). Returns vertices (4, 3) m and faces (2, 3)."""
    n = normal / np.linalg.norm(normal)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    centre = positions.mean(axis=0) if len(positions) else point
    centre = centre - np.dot(centre - point, n) * n
    half = max(0.05, 1.5 * float(np.ptp(positions, axis=0).max())) if len(positions) else 0.05
    corners = [centre + half * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return np.array(corners), np.array([[0, 1, 2], [0, 2, 3]])


@contextmanager
def _recorder(rrd: Path, model: Any, scene: Any, full: bool = False):
    """A Rerun recorder with the walls logged as static meshes (plane walls as a square patch); the
    particles on the recorder's default stride, or at every output with `full`."""
    from workbench.recording import RerunRecorder, output_count

    settings = scene.spec.simulation
    rec = RerunRecorder(
        rrd,
        particle_radius=np.asarray(model.particle_radius),
        bond_pairs=np.asarray(model.bond_pairs),
        every=1 if full else None,
        output_count=output_count(settings.duration, settings.output_interval_s),
    )
    try:
        positions = np.concatenate([scene.spec.spheres.position] + [b.positions for b in scene.bodies])
        for wall in scene.walls:
            if wall.kind == "plane":
                vertices, faces = _plane_patch(wall.point, wall.normal, positions)
            else:
                vertices, faces = wall.vertices, wall.faces
            rec.log_mesh(f"world/walls/{wall.name}", vertices, faces)
        yield rec
    except BaseException:
        rec.abort()
        raise
    rec.close()


def _print_summary(s: dict[str, Any]) -> None:
    click.echo(f"wrote {s['result']}" + (f" and {s['recording']}" if s["recording"] else ""))
    click.echo(
        f"  {s['particle_count']} particles, {s['bond_count']} bonds ({s['bonds_intact']} intact at the end)"
    )
    click.echo(
        f"  {s['step_count']} steps of {s['time_step_s']:.4g} s to t = {s['simulated_time_s']:.4g} s, "
        f"{s['output_count']} outputs, {s['wall_time_s']:.1f} s wall"
        + (f", {s['steps_per_second']:,.0f} steps/s" if s["steps_per_second"] else "")
    )
    if s.get("startup_s") is not None:
        click.echo(
            f"  first step {s['startup_s']:.2f} s after {CLOCK_ORIGIN} "
            f"({s['startup_cpu_s']:.2f} s of CPU time)"
        )
    for name, w in s["walls"].items():
        imp = ", ".join(f"{v:.4g}" for v in w["impulse_Ns"])
        click.echo(
            f"  wall {name}: peak force {w['peak_force_N']:.4g} N at t = {w['peak_time_s']:.4g} s, "
            f"impulse [{imp}] N s"
        )
    for ref, digest in s["cards"].items():
        click.echo(f"  card {ref} sha256 {digest[:16]}...")
    for note in s["notes"]:
        click.echo(f"  note: {note}")


@click.command("run")
@click.argument("spec_path", metavar="SPEC", type=click.Path(path_type=Path))
@click.option(
    "--out",
    "-o",
    default=None,
    type=click.Path(path_type=Path),
    help="Result file (.h5), required; written atomically, only when the run succeeds.",
)
@click.option(
    "--device", default=None, help="Warp device: cpu | cuda:0 (default: the spec's simulation.device)."
)
@click.option(
    "--rrd",
    type=click.Path(path_type=Path),
    default=None,
    help="Also write a Rerun recording (.rrd); open it with `rerun FILE.rrd`.",
)
@click.option(
    "--library",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="User material library folder (default: $WORKBENCH_LIBRARY or the per-user folder).",
)
@click.option(
    "--check",
    is_flag=True,
    help="Validate the spec and build the scene (cards, files, packing), run nothing.",
)
@click.option(
    "--full",
    is_flag=True,
    help="Particle series float64 as computed (default: float32 to a stated precision) and every "
    "output in --rrd.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary (or the error) as JSON on stdout.")
@click.option(
    "--profile-start",
    is_flag=True,
    help="Print on stderr where the start-up went (s per phase, from process start to the first step).",
)
def run(
    spec_path: Path,
    out: Path | None,
    device: str | None,
    rrd: Path | None,
    library: Path | None,
    check: bool,
    as_json: bool,
    profile_start: bool = False,
    full: bool = False,
) -> None:
    """Run the scene SPEC (TOML or JSON, SI units) and write its HDF5 result to --out.

    \b
    Exit status: 0 done; 2 bad input (nothing is run); 1 the run failed (for example
    SimulationUnstable); 130 interrupted. Only a finished run leaves files at --out / --rrd.
    The spec format and examples: workbench/examples/scenes/README.md.
    """
    profile = StartProfile()
    try:
        summary = execute(
            spec_path, out, device, rrd, library, progress=True, check=check, profile=profile, full=full
        )
    except _Fail as exc:
        if as_json:
            click.echo(json.dumps({"ok": False, "exit_status": exc.code, "error": str(exc)}))
        fail(exc.code, str(exc))
    if profile_start:
        click.echo("\n".join(profile.lines()), err=True)
    if as_json:
        click.echo(json.dumps({"ok": True, **summary}, indent=2))
    elif check:
        _print_plan(summary)
    else:
        _print_summary(summary)
