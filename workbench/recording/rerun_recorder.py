"""Write a simulation to a Rerun recording on a ``sim_time`` timeline.

:class:`RerunRecorder` is an engine observer (``on_output``): it logs the force magnitude on each wall
(``walls/<name>/force``) at every output, and one output in ``every`` (and the last) the particles
(``world/particles``: float32 positions coloured by speed, RGB uint8; the radii once, static), the
bonds (``world/bonds/intact``: segments coloured by stress ratio, ``world/bonds/broken``: thin grey
segments between the particles of every broken bond). By default ``every`` is the smallest stride
that keeps the particle and bond data within ``PARTICLE_BUDGET_BYTES`` over the run
(:func:`particle_stride`), so the file size follows the particle count, not the run's length alone.
Studies add their own curves (:meth:`log_series`), maps (:meth:`log_images`) and geometry
(:meth:`log_mesh`). The file is written to a temporary file in the same folder and moved into place
by :meth:`close`, so an interrupted run leaves nothing half-written under the requested name.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import uuid
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from workbench.recording.colormap import stress, viridis

TIMELINE = "sim_time"
_BROKEN_COLOR = (110, 110, 110)

#: particle and bond data of a recording by default, bytes as logged (Rerun compresses them further)
PARTICLE_BUDGET_BYTES = 48 * 2**20


def frame_bytes(particle_count: int, bond_count: int = 0) -> int:
    """Bytes one particle frame logs: per particle a float32 position (12) and an RGBA colour (4); per
    bond two float32 end points (24), a colour (4) and its strip offset (4)."""
    return 16 * int(particle_count) + 32 * int(bond_count)


def particle_stride(
    output_count: int, particle_count: int, bond_count: int = 0, budget_bytes: int = PARTICLE_BUDGET_BYTES
) -> int:
    """The smallest stride ``every`` whose ceil(output_count / every) particle frames fit ``budget_bytes``
    (at least 1; one frame when even a single frame exceeds the budget)."""
    frames = max(1, int(budget_bytes) // max(1, frame_bytes(particle_count, bond_count)))
    return max(1, math.ceil(int(output_count) / frames))


def output_count(duration: float, output_interval: float) -> int:
    """The number of outputs ``Simulation.run(duration, output_interval)`` emits (t = 0 and the end
    included), to size the stride before the run."""
    return int(math.ceil(duration / output_interval - 1e-9)) + 1


def default_blueprint(
    spatial_origin: str = "world",
    series: Sequence[str] = ("/force/**", "/walls/**"),
    images: Sequence[tuple[str, str]] = (("sensor", "sensor pressure, frames"),),
) -> rrb.Blueprint:
    """A 3D view, a plot of the scalar series and the 2-D maps (stacked), side by side.

    ``series``: entity path patterns plotted against sim_time (the wall forces this recorder logs and a
    study's ``force/...`` curves); ``images``: (origin, title) of each 2-D view.
    """
    maps = [rrb.Spatial2DView(origin=origin, name=title) for origin, title in images]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=spatial_origin, name="particles and walls"),
            rrb.TimeSeriesView(origin="/", contents=[f"+ {p}" for p in series], name="forces (N)"),
            *([maps[0]] if len(maps) == 1 else [rrb.Vertical(*maps)] if maps else []),
            column_shares=[2, 2, 1] if maps else [1, 1],
        ),
        collapse_panels=True,
    )


class RerunRecorder:
    """Records particles, bonds and wall forces of a run into ``path`` (.rrd).

    ``particle_radius`` (n,) m and ``bond_pairs`` (m, 2) global ids come from the model;
    ``speed_max`` m/s sets the top of the speed colour scale (None: the fastest particle at the
    first output). ``every``: log the particles and bonds of one output in ``every`` (and of the last
    output); None: :func:`particle_stride` of ``output_count`` (the outputs the run will emit, see
    :func:`output_count`) within ``budget_bytes``, or every output when ``output_count`` is None.
    Wall forces are logged at every output regardless.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        particle_radius: np.ndarray,
        bond_pairs: np.ndarray | None = None,
        application_id: str = "transplanter-workbench",
        blueprint: rrb.Blueprint | None = None,
        speed_max: float | None = None,
        every: int | None = None,
        output_count: int | None = None,
        budget_bytes: int = PARTICLE_BUDGET_BYTES,
    ) -> None:
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise ValueError(f"recording path {self.path}: folder {self.path.parent} does not exist")
        if every is not None and every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self._tmp = self.path.with_name(f".{self.path.name}.{uuid.uuid4().hex[:8]}.tmp")
        self.radius = np.asarray(particle_radius, dtype=np.float32).reshape(-1)
        self.bond_pairs = (
            np.zeros((0, 2), np.int64) if bond_pairs is None else np.asarray(bond_pairs).reshape(-1, 2)
        )
        self.speed_max = speed_max
        if every is None:
            every = (
                1
                if output_count is None
                else particle_stride(output_count, len(self.radius), len(self.bond_pairs), budget_bytes)
            )
        self.every = int(every)
        self._outputs = 0
        self._pending = None  # the latest output whose particles were not logged
        self.rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4().hex)
        self.rec.save(str(self._tmp), default_blueprint=blueprint or default_blueprint())
        self._closed = False
        # what does not change over the run is logged once, static
        self.rec.log("world/particles", rr.Points3D.from_fields(radii=self.radius), static=True)
        if len(self.bond_pairs):
            thin = float(self.radius.min())
            self.rec.log("world/bonds/intact", rr.LineStrips3D.from_fields(radii=0.15 * thin), static=True)
            self.rec.log(
                "world/bonds/broken",
                rr.LineStrips3D.from_fields(radii=0.05 * thin, colors=_BROKEN_COLOR),
                static=True,
            )

    def frame_indices(self, count: int) -> np.ndarray:
        """The outputs (0-based, of ``count``) whose particles this recorder logs: the stride and the last.
        Studies log their own per-output 3-D data (a moving part, say) at the same outputs."""
        index = np.arange(0, count, self.every)
        return index if count == 0 or index[-1] == count - 1 else np.append(index, count - 1)

    # -- engine observer -------------------------------------------------------------------------
    def on_output(self, frame) -> None:
        """Log the wall forces of one output ``Frame``, and its particles and bonds on the stride."""
        index = self._outputs
        self._outputs += 1
        self.rec.set_time(TIMELINE, duration=float(frame.time))
        for i, name in enumerate(frame.wall_names):
            self.rec.log(f"walls/{name}/force", rr.Scalars(float(np.linalg.norm(frame.wall_force[i]))))
        if index % self.every:
            self._pending = frame
            return
        self._pending = None
        self._log_particles(frame)

    def _log_particles(self, frame) -> None:
        pos = np.asarray(frame.particle_position, dtype=np.float32)
        speed = np.linalg.norm(frame.particle_velocity, axis=1)
        if self.speed_max is None:
            self.speed_max = max(float(speed.max()), 1e-9)
        self.rec.log("world/particles", rr.Points3D(pos, colors=viridis(speed, 0.0, self.speed_max)))
        if len(self.bond_pairs):
            intact = np.asarray(frame.bond_intact, dtype=bool)
            segments = pos[self.bond_pairs]  # (m, 2, 3) float32
            ratio = np.asarray(frame.bond_stress_ratio)[intact]
            self.rec.log("world/bonds/intact", rr.LineStrips3D(segments[intact], colors=stress(ratio)))
            self.rec.log("world/bonds/broken", rr.LineStrips3D(segments[~intact]))

    # -- study data ------------------------------------------------------------------------------
    def log_mesh(
        self, entity: str, vertices, faces, color=(150, 160, 175), time: float | None = None
    ) -> None:
        """A triangle mesh, vertices (v,3) m, faces (f,3): static, or at ``time`` s."""
        mesh = rr.Mesh3D(
            vertex_positions=np.asarray(vertices, dtype=np.float32),
            triangle_indices=np.asarray(faces, dtype=np.uint32),
            albedo_factor=(*color, 255),
        )
        if time is None:
            self.rec.log(entity, mesh, static=True)
        else:
            self.rec.set_time(TIMELINE, duration=float(time))
            self.rec.log(entity, mesh)

    def log_series(
        self, entity: str, times, values, name: str | None = None, color=None, step: bool = False
    ) -> None:
        """A scalar curve: values at times (k,) s. ``step``: hold each value until the next time."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if t.shape != v.shape:
            raise ValueError(f"{entity}: times {t.shape} and values {v.shape} differ in length")
        if step and t.size > 1:
            t = np.repeat(t, 2)[1:]
            v = np.repeat(v, 2)[:-1]
        style = rr.SeriesLines(names=name or entity.rsplit("/", 1)[-1], colors=color)
        self.rec.log(entity, style, static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=t)],
            columns=rr.Scalars.columns(scalars=v),
        )

    def log_images(self, entity: str, times, maps, vmax: float, vmin: float = 0.0) -> None:
        """2-D maps (k, rows, cols) at times (k,) s as viridis RGB images scaled over [vmin, vmax]."""
        for t, m in zip(np.asarray(times, dtype=np.float64), np.asarray(maps), strict=True):
            self.rec.set_time(TIMELINE, duration=float(t))
            self.rec.log(entity, rr.Image(viridis(m, vmin, vmax)))

    def log_text(self, entity: str, text: str) -> None:
        """A static markdown note (the run's summary, say)."""
        self.rec.log(entity, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)

    # -- life cycle ------------------------------------------------------------------------------
    def close(self) -> Path:
        """Finish the file and move it to ``path``. Returns the path."""
        if self._closed:
            return self.path
        self._closed = True
        try:
            if self._pending is not None:  # the run's last state, off the stride
                self.rec.set_time(TIMELINE, duration=float(self._pending.time))
                self._log_particles(self._pending)
                self._pending = None
            self.rec.flush()
            self.rec.disconnect()
            os.replace(self._tmp, self.path)
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise
        return self.path

    def abort(self) -> None:
        """Drop the recording: nothing is left under ``path`` or the temporary name."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.disconnect()
        finally:
            self._tmp.unlink(missing_ok=True)


def _rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else (shutil.which("rerun") or "rerun")


def entity_paths(path: str | os.PathLike) -> set[str]:
    """The entity paths of the recording's data (not its blueprint or properties), via ``rerun rrd print``.

    Raises RuntimeError if ``rerun rrd verify`` rejects the file.
    """
    env = {**os.environ, "RERUN_ANALYTICS": "0"}  # no usage-data prompt in captured output
    verify = subprocess.run(
        [_rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, env=env
    )
    if verify.returncode != 0:
        raise RuntimeError(
            f"rerun rrd verify {path} failed: {verify.stderr.strip() or verify.stdout.strip()}"
        )
    out = subprocess.run(
        [_rerun_cli(), "rrd", "print", str(path)], capture_output=True, text=True, env=env, check=True
    )
    paths = set()
    store = None  # the store the following chunks belong to: "Recording" or "Blueprint"
    for line in out.stdout.splitlines():
        if line.strip() in ("Recording,", "Blueprint,"):
            store = line.strip()[:-1]
            continue
        m = re.match(r"Chunk\(\S+\) with \d+ rows \([^)]*\) - (\S+) - ", line)
        if m and store == "Recording" and not m.group(1).startswith("/__"):
            paths.add(m.group(1))
    return paths
