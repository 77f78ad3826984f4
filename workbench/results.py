"""HDF5 result files: `ResultWriter` (an engine observer that streams a run to disk atomically) and
`read_results` (which validates the schema and refuses damaged files with `ResultsError`).

Layout, schema version 2 (SI units; n_out outputs, n particles, m bonds, w walls):

    /time                          [n_out]        s
    /step                          [n_out]        step index of each output
    /particles/position            [n_out, n, 3]  m
    /particles/velocity            [n_out, n, 3]  m/s
    /particles/angular_velocity    [n_out, n, 3]  rad/s
    /particles/radius              [n]            m
    /particles/mass                [n]            kg
    /walls/NAME/force              [n_out, 3]     N, force of the particles on the wall at the output step
    /walls/NAME/torque             [n_out, 3]     N m, about the world origin
    /walls/NAME/impulse            [n_out, 3]     N s, cumulative since t = 0, summed over every step
    /walls/NAME/peak_force         [n_out]        N, largest |total wall force| over the steps since the
                                                  previous output
    /walls/NAME/peak_normal_force  [n_out]        N, the same along a plane wall's normal (NaN for meshes)
    /walls/NAME/triangle_impulse   [n_out, f, 3]  N s, per triangle of a mesh wall since the previous output
                                                  (only when the writer was asked for it)
    /bonds/pairs                   [m, 2]         global particle indices
    /bonds/intact                  [n_out, m]     bool

Storage. Every dataset but scalars goes through h5py's shuffle filter and gzip (level GZIP_LEVEL), with
a Fletcher-32 checksum on the time series, all lossless: time, steps, wall series, radii, masses and
bond states read back bit for bit. The particle series are chunked CHUNK_ROWS outputs x up to
CHUNK_PARTICLES particles (x 3), which suits reading one output or one particle's history, and are
stored one of two ways (root attribute `particle_storage`):

- "full": the frames' own values (float64 from the engine), unrounded.
- "compact": each float64 value rounded to the nearest multiple of a power-of-two step that follows
  the scene (`compact_quanta`, rule QUANTUM_RULE): with R the smallest particle radius, dt the time step
  and V the speed scale (the fastest initial particle, surface (|w| R) or wall speed, and the free-fall
  speed sqrt(2 a L) across the scene, a the largest acceleration the external forces give a free
  particle and L the diagonal of the box around the particles and walls, at least 2 R_max; at least
  SPEED_FLOOR), the steps are at most
      position          POSITION_FRACTION x min(R, V dt)   (V dt: the fastest particle's travel in a
                                                           step; a contact or bond oscillation that dt
                                                           resolves, >= 20 steps a period, has an
                                                           amplitude >= 3 v dt at the speed v)
      velocity          VELOCITY_FRACTION x V
      angular velocity  ANGULAR_FRACTION x V / R
  so the error is at most half a step: 1/128 of min(R, V dt), 1/32768 of V, 1/2048 of V / R. Stored as
  float32, which holds the rounded values exactly while |value| / step < 2^24; a position series whose
  scene box (widened by L) does not fit is stored float64 (its low mantissa bytes are zero, so it still
  compresses). The default pot's file is 4.3x smaller than "full" (what is left is mostly the particles'
  vibration, which does not compress). Values that arrive as float32 are stored as they are.

Each particle series states its precision in attributes: `quantum` (the rounding step, SI; 0 when not
rounded), `max_error` (the largest |stored - computed| over the file, SI), `scale` (the scale the step
follows, SI), `relative_error` (max_error / scale) and `precision` (the same in words); the root holds
`quantum_rule` (text) and `particle_scales` (JSON: radius_min, time_step, speed, length, angular
speed). Schema version 1 (no compression, no precision attributes) and schema 2 files written with the
fixed steps of earlier versions (2^-18 m, 2^-7 m/s, 4 rad/s; no scale attributes) read the same way.

Root attributes: schema_version, spec (JSON), cards (JSON), package_version, time_step (s), created
(UTC ISO 8601), complete, output_count, particle_storage, final_time (s), step_count,
time_step_source and time_step_bounds (JSON, s) when the model reports them, plus the writer's
`extra_attrs`. Study data (sensor frames, summaries) goes into further top-level groups through
`ResultWriter.add_group`.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from workbench import __version__

SCHEMA_VERSION = 2
#: compact storage: the step of each particle series is the largest power of two at most these
#: fractions of the scene's scales (see the module docstring and `compact_quanta`)
POSITION_FRACTION = 2.0**-6
VELOCITY_FRACTION = 2.0**-14
ANGULAR_FRACTION = 2.0**-10
#: m/s, the least speed scale (a scene at rest with no forces)
SPEED_FLOOR = 1e-3
QUANTUM_RULE = (
    "power-of-two steps: position <= 2^-6 min(R_min, V dt), velocity <= 2^-14 V, angular velocity "
    "<= 2^-10 V / R_min; V = max(initial particle speeds, |w| R, wall speeds, sqrt(2 a L), 1 mm/s), "
    "a the largest external acceleration of a free particle, L the scene box diagonal (>= 2 R_max)"
)
PARTICLE_SERIES = ("position", "velocity", "angular_velocity")
#: gzip level of every compressed dataset (4: within 5 % of level 9's size at a third of its time)
GZIP_LEVEL = 4
#: chunks of the particle series: up to CHUNK_ROWS outputs of up to CHUNK_PARTICLES particles
CHUNK_ROWS = 32
CHUNK_PARTICLES = 1024
#: rows held in memory per time series before they go to disk as whole chunks, bytes at most
_BUFFER_BYTES = 16 * 2**20
RESERVED_GROUPS = ("time", "step", "particles", "walls", "bonds")
_JSON_ATTRS = "_json_attrs"
_UNITS = {
    "time": "s",
    "position": "m",
    "velocity": "m/s",
    "angular_velocity": "rad/s",
    "radius": "m",
    "mass": "kg",
    "force": "N",
    "torque": "N m",
    "impulse": "N s",
    "peak_force": "N",
    "peak_normal_force": "N",
    "triangle_impulse": "N s",
}


class ResultsError(Exception):
    """A result file that cannot be written or read; the message names the file and what is wrong."""

    def __init__(self, path: str | Path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def _numpy(value: Any) -> np.ndarray:
    """Warp arrays expose .numpy(); everything else goes through np.asarray."""
    return np.asarray(value.numpy() if hasattr(value, "numpy") else value)


def _json(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)


def _set_attrs(node: h5py.HLObject, attrs: dict[str, Any]) -> None:
    """Scalars, strings and arrays are stored as they are; dicts and lists as JSON (listed in _json_attrs)."""
    json_names = list(node.attrs.get(_JSON_ATTRS, "").split()) if _JSON_ATTRS in node.attrs else []
    for key, value in attrs.items():
        if isinstance(value, dict | list | tuple) or value is None:
            node.attrs[key] = json.dumps(value, sort_keys=True, default=str)
            json_names.append(key)
        else:
            node.attrs[key] = value
    if json_names:
        node.attrs[_JSON_ATTRS] = " ".join(dict.fromkeys(json_names))


def _get_attrs(node: h5py.HLObject) -> dict[str, Any]:
    json_names = set(str(node.attrs.get(_JSON_ATTRS, "")).split())
    out: dict[str, Any] = {}
    for key, value in node.attrs.items():
        if key == _JSON_ATTRS:
            continue
        out[key] = (
            json.loads(value)
            if key in json_names
            else (value.item() if np.ndim(value) == 0 and hasattr(value, "item") else value)
        )
    return out


#: h5py options of every compressed dataset (lossless)
_GZIP = {"compression": "gzip", "compression_opts": GZIP_LEVEL, "shuffle": True}


def _compression(data: np.ndarray) -> dict[str, Any]:
    """h5py options for a static dataset: gzip with shuffle, except scalars, empty and string data."""
    if data.ndim == 0 or data.size == 0 or data.dtype.kind in "OSU":
        return {}
    return dict(_GZIP)


def _pow2_at_most(value: float) -> float:
    """The largest power of two <= value (value > 0, finite)."""
    _, exponent = np.frexp(value)
    return float(np.ldexp(1.0, int(exponent) - 1))


def _wall_extent_and_speed(model: Any) -> tuple[list[np.ndarray], float]:
    """Points (k, 3) of the model's walls (plane points, mesh vertices at t = 0), m, and their fastest
    speed, m/s."""
    points, speed = [], 0.0
    for w in getattr(model, "walls", None) or []:
        if getattr(w, "kind", None) == "plane":
            if w.point is not None:
                points.append(np.asarray(w.point, float).reshape(1, 3))
            if w.velocity is not None:
                speed = max(speed, float(np.linalg.norm(w.velocity)))
        else:
            vertices = w.vertices
            if getattr(w, "motion", None) is not None:
                vertices, vel = w.motion(0.0)
                speed = max(speed, float(np.linalg.norm(np.asarray(vel, float), axis=1).max()))
            if vertices is not None and len(vertices):
                points.append(np.asarray(vertices, float).reshape(-1, 3))
    return points, speed


def particle_scales(model: Any, time_step: float, frame: Any = None) -> dict[str, float]:
    """The scene's scales that the compact steps follow (see the module docstring), SI:
    radius_min (m), time_step (s), speed V (m/s), length min(R_min, V dt) (m), angular_speed V / R_min
    (rad/s), and position_bound (m), the largest |coordinate| expected (the scene box widened by its
    diagonal). model: the engine model (its initial state, walls and external forces); a model without
    them (a plain namespace with particle_radius) takes the state of ``frame``."""
    radius = _numpy(model.particle_radius).astype(np.float64).reshape(-1)
    n = len(radius)
    if n == 0:
        return {
            "radius_min": 0.0,
            "time_step": float(time_step),
            "speed": SPEED_FLOOR,
            "length": 0.0,
            "angular_speed": 0.0,
            "position_bound": 0.0,
        }
    r_min, r_max = float(radius.min()), float(radius.max())

    def state(model_name: str, frame_name: str) -> np.ndarray:
        value = getattr(model, model_name, None)
        if value is None and frame is not None:
            value = getattr(frame, frame_name, None)
        return np.zeros((n, 3)) if value is None else _numpy(value).astype(np.float64).reshape(n, 3)

    x0 = state("initial_position", "particle_position")
    v0 = state("initial_velocity", "particle_velocity")
    w0 = state("initial_angular_velocity", "particle_angular_velocity")
    wall_points, wall_speed = _wall_extent_and_speed(model)
    pts = np.concatenate([x0, *wall_points])
    finite = np.isfinite(pts).all(axis=1)
    pts = pts[finite] if finite.any() else np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    diagonal = max(float(np.linalg.norm(hi - lo)), 2.0 * r_max)
    accel = 0.0
    force = getattr(model, "external_force", None)
    mass = getattr(model, "particle_mass", None)
    if force is not None and mass is not None:
        free = ~np.asarray(getattr(model, "particle_kinematic", np.zeros(n, bool)), bool)
        if free.any():
            a = np.linalg.norm(np.asarray(force, float)[free], axis=1) / np.asarray(mass, float)[free]
            accel = float(np.nanmax(a))
    speeds = [
        float(np.nanmax(np.linalg.norm(v0, axis=1))),
        float(np.nanmax(np.linalg.norm(w0, axis=1) * radius)),
        wall_speed,
        float(np.sqrt(2.0 * accel * diagonal)),
        SPEED_FLOOR,
    ]
    speed = max(s for s in speeds if np.isfinite(s))
    dt = float(time_step)
    length = min(r_min, speed * dt) if np.isfinite(dt) and dt > 0 else r_min
    return {
        "radius_min": r_min,
        "time_step": dt,
        "speed": speed,
        "length": length,
        "angular_speed": speed / r_min,
        "position_bound": float(np.abs(np.stack([lo, hi])).max()) + diagonal,
    }


def compact_quanta(scales: dict[str, float]) -> dict[str, float]:
    """The rounding step (SI) of each particle series for ``particle_scales`` (0: not rounded, for a
    scene without particles)."""
    out = {}
    for key, scale, fraction in (
        ("position", scales["length"], POSITION_FRACTION),
        ("velocity", scales["speed"], VELOCITY_FRACTION),
        ("angular_velocity", scales["angular_speed"], ANGULAR_FRACTION),
    ):
        out[key] = _pow2_at_most(fraction * scale) if scale > 0 and np.isfinite(scale) else 0.0
    return out


#: the scale each particle series' step follows (a key of `particle_scales`)
_SCALE_OF = {"position": "length", "velocity": "speed", "angular_velocity": "angular_speed"}
#: float32 holds k x step exactly for |k| < 2^24
_FLOAT32_EXACT = 2.0**24


class _Series:
    """One dataset that grows along its first axis, written in whole chunks: rows wait in memory until
    a chunk's worth has come (or `flush`), so each chunk is compressed once."""

    def __init__(self, ds: h5py.Dataset, block_rows: int):
        self.ds = ds
        self.block = max(1, block_rows)
        self.rows: list[np.ndarray] = []

    def append(self, value: np.ndarray) -> None:
        self.rows.append(value)
        if len(self.rows) >= self.block:
            self.flush()

    def flush(self) -> None:
        if not self.rows:
            return
        start = self.ds.shape[0]
        self.ds.resize(start + len(self.rows), axis=0)
        self.ds[start:] = np.stack(self.rows)
        self.rows.clear()


def _precision_text(key: str, dtype: np.dtype, quantum: float, max_error: float, scale: float) -> str:
    unit = _UNITS[key]
    if quantum > 0.0:
        name = {"position": "min(R_min, V dt)", "velocity": "V", "angular_velocity": "V / R_min"}[key]
        return (
            f"{np.dtype(dtype).name}, rounded to multiples of {quantum:.4g} {unit}; "
            f"largest error in this file {max_error:.3g} {unit} = {max_error / scale:.3g} of "
            f"{name} = {scale:.4g} {unit}"
        )
    return f"{np.dtype(dtype).name}, as computed (not rounded)"


class ResultWriter:
    """Engine observer that writes the result file of one run.

    path: final file name; data goes to a temporary file in the same folder, which `close()` moves onto
    `path` with `os.replace` after a successful HDF5 close, and which `abort()` (or leaving a `with`
    block by any exception, KeyboardInterrupt included) removes. An existing file at `path` is untouched
    until the replace. model: the finalized engine model (`particle_radius`, `particle_mass`,
    `bond_pairs`, `wall_names`). spec_json / cards_json: the resolved spec and material cards (JSON text
    or JSON-able objects). extra_attrs: more root attributes. time_step: s, taken from the simulation at
    `on_start` when not given. triangle_impulse: also store per-triangle impulses of mesh walls.
    compact: round the particle series to steps that follow the scene (`particle_scales`,
    `compact_quanta`; the module docstring states the rule) and store them float32 where that holds
    them exactly; False keeps the frames' values (float64 from the engine). Everything else is exact
    either way.

    Time series grow in whole compressed chunks (a chunk's rows wait in memory, at most about 16 MB
    per series), so long runs stream to disk."""

    def __init__(
        self,
        path: str | Path,
        model: Any,
        spec_json: Any,
        cards_json: Any,
        extra_attrs: dict[str, Any] | None = None,
        *,
        time_step: float | None = None,
        triangle_impulse: bool = False,
        compact: bool = False,
    ):
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise ResultsError(self.path, f"folder {self.path.parent} does not exist")
        self._tmp = self.path.parent / f".{self.path.name}.{uuid.uuid4().hex[:8]}.tmp"
        self._triangles = triangle_impulse
        self.compact = bool(compact)
        self._count = 0
        self._closed = False
        self._series_by_name: dict[str, _Series] = {}
        self._quantum: dict[str, float] = {}
        self._max_error: dict[str, float] = {}
        self._model = model
        self._time_step = time_step
        self.scales: dict[str, float] | None = None  # particle_scales, set at the first output
        self.radius = _numpy(model.particle_radius).astype(np.float64)
        self.mass = _numpy(getattr(model, "particle_mass", np.full(self.radius.shape, np.nan)))
        pairs = getattr(model, "bond_pairs", None)
        self.bond_pairs = np.zeros((0, 2), np.int64) if pairs is None else _numpy(pairs).reshape(-1, 2)
        self.wall_names = [str(w) for w in getattr(model, "wall_names", [])]
        try:
            self._file = h5py.File(self._tmp, "w")
        except OSError as exc:
            raise ResultsError(
                self.path, f"cannot create the result file in {self.path.parent}: {exc}"
            ) from None
        try:
            self._write_static(model, spec_json, cards_json, extra_attrs or {}, time_step)
        except BaseException:
            self.abort()
            raise

    # ------------------------------------------------------------------------------------- layout

    def _write_static(
        self, model: Any, spec_json: Any, cards_json: Any, extra: dict[str, Any], time_step
    ) -> None:
        f = self._file
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["spec"] = _json(spec_json)
        f.attrs["cards"] = _json(cards_json)
        f.attrs["package_version"] = __version__
        f.attrs["time_step"] = np.nan if time_step is None else float(time_step)
        f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        f.attrs["complete"] = False
        f.attrs["output_count"] = 0
        f.attrs["particle_storage"] = "compact" if self.compact else "full"
        if getattr(model, "time_step_source", None) is not None:
            _set_attrs(
                f,
                {
                    "time_step_source": str(model.time_step_source),
                    "time_step_bounds": dict(getattr(model, "time_step_bounds", {}) or {}),
                },
            )
        _set_attrs(f, extra)
        self._series("time", (), np.float64)
        self._series("step", (), np.int64)
        particles = f.create_group("particles")
        self._static(particles, "radius", self.radius)
        self._static(particles, "mass", self.mass.astype(np.float64))
        walls = f.create_group("walls")
        for name in self.wall_names:
            group = walls.create_group(name)
            for key in ("force", "torque", "impulse"):
                self._series(f"walls/{name}/{key}", (3,), np.float64)
            for key in ("peak_force", "peak_normal_force"):
                self._series(f"walls/{name}/{key}", (), np.float64)
            group.attrs["index"] = self.wall_names.index(name)
        bonds = f.create_group("bonds")
        self._static(bonds, "pairs", self.bond_pairs.astype(np.int64))
        self._series("bonds/intact", (len(self.bond_pairs),), np.bool_)

    def _static(self, group: h5py.Group, name: str, data: np.ndarray) -> None:
        ds = group.create_dataset(name, data=data, **_compression(data))
        ds.attrs["units"] = _UNITS.get(name, "")

    def _series(
        self, name: str, row: tuple[int, ...], dtype: Any, chunks: tuple[int, ...] | None = None
    ) -> h5py.Dataset:
        """A dataset that grows along its first axis, compressed. chunks: None gives chunks of about
        256 kB (at least one row, at most 1024)."""
        row_bytes = max(1, int(np.prod(row, dtype=np.int64)) * np.dtype(dtype).itemsize)
        if chunks is None:
            chunks = (max(1, min(1024, (256 * 1024) // row_bytes)), *row)
        sized = all(row) or not row
        ds = self._file.create_dataset(
            name,
            shape=(0, *row),
            maxshape=(None, *row),
            dtype=dtype,
            chunks=chunks if sized else None,
            **({**_GZIP, "fletcher32": True} if sized else {}),
        )
        ds.attrs["units"] = _UNITS.get(name.rsplit("/", 1)[-1], "")
        block = min(chunks[0], max(1, _BUFFER_BYTES // row_bytes))
        self._series_by_name[name] = _Series(ds, block)
        return ds

    def _scene_scales(self, frame: Any) -> dict[str, float]:
        """`particle_scales` of the model at the run's time step; recorded in the root attributes."""
        dt = self._time_step
        if dt is None:
            dt = float(self._file.attrs["time_step"])
        if not np.isfinite(dt):
            dt = float(getattr(self._model, "time_step", np.nan))
        scales = particle_scales(self._model, dt, frame)
        _set_attrs(self._file, {"quantum_rule": QUANTUM_RULE, "particle_scales": scales})
        return scales

    def _particle_series(self, key: str, dtype: Any) -> None:
        n = len(self.radius)
        dtype = np.dtype(dtype)
        rounded = self.compact and dtype != np.float32
        q = compact_quanta(self.scales)[key] if rounded else 0.0
        stored = dtype
        if rounded or dtype == np.float32:
            stored = np.dtype(np.float32)
            if key == "position" and q > 0 and self.scales["position_bound"] / q >= _FLOAT32_EXACT:
                stored = np.dtype(np.float64)  # float32 would round the far positions further
        rows = max(1, min(CHUNK_ROWS, _BUFFER_BYTES // max(1, n * 3 * stored.itemsize)))
        chunks = (rows, max(1, min(n, CHUNK_PARTICLES)), 3)
        ds = self._series(f"particles/{key}", (n, 3), stored, chunks=chunks)
        self._quantum[key] = q
        self._max_error[key] = 0.0
        ds.attrs["quantum"] = q
        if rounded:
            ds.attrs["scale"] = self.scales[_SCALE_OF[key]]

    def _check_row(self, name: str, value: np.ndarray) -> None:
        expected = self._series_by_name[name].ds.shape[1:]
        if value.shape != expected:
            raise ValueError(f"{name}: frame gives shape {value.shape}, the result expects {expected}")

    def _append(self, name: str, value: Any) -> None:
        series = self._series_by_name[name]
        value = np.asarray(value, dtype=series.ds.dtype)
        self._check_row(name, value)
        series.append(value)

    def _append_particles(self, key: str, value: np.ndarray) -> None:
        """Append one particle row, rounded to the series' quantum (tracking the largest error)."""
        name = f"particles/{key}"
        q = self._quantum[key]
        if q > 0.0:
            exact = value.astype(np.float64, copy=False)
            stored = (np.round(exact / q) * q).astype(self._series_by_name[name].ds.dtype)
            error = np.abs(stored - exact)
            finite = np.isfinite(error)
            if finite.any():
                self._max_error[key] = max(self._max_error[key], float(error[finite].max()))
            value = stored
        self._series_by_name[name].append(np.asarray(value, dtype=self._series_by_name[name].ds.dtype))

    # ----------------------------------------------------------------------------------- observer

    def on_start(self, sim: Any) -> None:
        self._file.attrs["time_step"] = float(sim.time_step)
        if self._time_step is None:
            self._time_step = float(sim.time_step)

    def on_output(self, frame: Any) -> None:
        """Append one output row from an engine `Frame`."""
        if self._closed:
            raise RuntimeError(f"{self.path}: the writer is closed")
        state = {key: _numpy(getattr(frame, f"particle_{key}")) for key in PARTICLE_SERIES}
        if self._count == 0:
            if self.compact:
                self.scales = self._scene_scales(frame)
            for key, data in state.items():
                self._particle_series(key, data.dtype if data.dtype.kind == "f" else np.float64)
            if self._triangles:
                for name, tri in (getattr(frame, "triangle_impulse", None) or {}).items():
                    self._series(f"walls/{name}/triangle_impulse", _numpy(tri).shape, np.float64)
        for key, data in state.items():  # check the whole frame before any row is kept
            self._check_row(f"particles/{key}", data)
        names = list(frame.wall_names)
        if names != self.wall_names:
            raise ValueError(f"frame walls {names} differ from the model's {self.wall_names}")
        for key, data in state.items():
            self._append_particles(key, data)
        self._append("time", frame.time)
        self._append("step", frame.step)
        per_wall = {
            "force": _numpy(frame.wall_force),
            "torque": _numpy(frame.wall_torque),
            "impulse": _numpy(frame.wall_impulse),
            "peak_force": _numpy(frame.wall_peak_force),
            "peak_normal_force": _numpy(frame.wall_peak_normal_force),
        }
        for w, name in enumerate(names):
            for key, data in per_wall.items():
                self._append(f"walls/{name}/{key}", data[w])
            if self._triangles and f"walls/{name}/triangle_impulse" in self._series_by_name:
                self._append(f"walls/{name}/triangle_impulse", _numpy(frame.triangle_impulse[name]))
        self._append("bonds/intact", _numpy(frame.bond_intact).astype(bool))
        self._count += 1
        self._file.attrs["output_count"] = self._count

    def on_finish(self, sim: Any) -> None:
        self._file.attrs["final_time"] = float(sim.time)
        self._file.attrs["step_count"] = int(sim.step_count)

    # -------------------------------------------------------------------------------- study data

    def add_group(
        self, name: str, arrays: dict[str, Any] | None = None, attrs: dict[str, Any] | None = None
    ) -> None:
        """Add study data: `/name/<key>` datasets from `arrays` (a nested dict makes a sub-group) and
        attributes from `attrs` (dicts and lists are stored as JSON). `name` may be a path ("drop/sensor")
        but not one of the contract's groups. Arrays are stored losslessly (gzip with shuffle)."""
        top = name.strip("/").split("/")[0]
        if not top or top in RESERVED_GROUPS:
            raise ValueError(f"add_group: name must not be empty or one of {RESERVED_GROUPS}, got {name!r}")
        group = self._file.require_group(name.strip("/"))
        self._fill_group(group, arrays or {})
        _set_attrs(group, attrs or {})

    def _fill_group(self, group: h5py.Group, arrays: dict[str, Any]) -> None:
        for key, value in arrays.items():
            if isinstance(value, dict):
                self._fill_group(group.require_group(key), value)
            else:
                data = np.asarray(value)
                if data.dtype.kind in "OU":
                    data = data.astype(h5py.string_dtype())
                group.create_dataset(key, data=data, **_compression(data))

    # ---------------------------------------------------------------------------------- finishing

    def close(self) -> Path:
        """Finish the file and move it onto the final name. Returns the final path."""
        if self._closed:
            return self.path
        try:
            if self._count == 0:
                if self.compact:
                    self.scales = self._scene_scales(None)
                for key in PARTICLE_SERIES:
                    self._particle_series(key, np.float64)
            for series in self._series_by_name.values():
                series.flush()
            for key in PARTICLE_SERIES:
                ds = self._file[f"particles/{key}"]
                ds.attrs["max_error"] = self._max_error[key]
                scale = float(ds.attrs.get("scale", 0.0))
                if scale > 0:
                    ds.attrs["relative_error"] = self._max_error[key] / scale
                ds.attrs["precision"] = _precision_text(
                    key, ds.dtype, self._quantum[key], self._max_error[key], scale
                )
            self._file.attrs["complete"] = True
            self._file.close()
            with open(self._tmp, "rb") as handle:
                os.fsync(handle.fileno())
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._closed = True
        return self.path

    def abort(self) -> None:
        """Drop the temporary file; the final name is left as it was."""
        self._closed = True
        try:
            if self._file.id.valid:
                self._file.close()
        except Exception:  # noqa: BLE001 - the file is being thrown away anyway
            pass
        try:
            self._tmp.unlink()
        except FileNotFoundError:
            pass

    @property
    def output_count(self) -> int:
        return self._count

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


# ----------------------------------------------------------------------------------------------- reading


@dataclass
class WallResult:
    """Time series of one wall (see the module docstring for units and shapes)."""

    force: np.ndarray
    torque: np.ndarray
    impulse: np.ndarray
    peak_force: np.ndarray
    peak_normal_force: np.ndarray
    triangle_impulse: np.ndarray | None = None


@dataclass
class Group:
    """A study-data group: datasets, attributes and sub-groups."""

    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    groups: dict[str, Group] = field(default_factory=dict)


class ParticlePrecision(dict):
    """Per particle series ("position", "velocity", "angular_velocity"): the largest |stored - computed|
    in the file, SI (0: exact), as a dict; and, for files whose steps follow the scene, `quantum` (the
    steps), `scale` (the scale each step follows), `relative` (error / scale), `scales`
    (`particle_scales`) and `rule` (QUANTUM_RULE as written); empty where the file has none."""

    def __init__(self, errors, quantum=None, scale=None, scales=None, rule=""):
        super().__init__(errors)
        self.quantum = dict(quantum or {})
        self.scale = dict(scale or {})
        self.relative = {k: self[k] / v for k, v in self.scale.items() if v > 0}
        self.scales = dict(scales or {})
        self.rule = str(rule)


@dataclass
class Results:
    """A validated result file in memory. Particle time series are None when read with particles=False;
    they come back in their stored dtype (float32 in compact files, see `particle_precision`)."""

    path: Path
    schema_version: int
    time: np.ndarray
    step: np.ndarray
    particle_radius: np.ndarray
    particle_mass: np.ndarray
    particle_position: np.ndarray | None
    particle_velocity: np.ndarray | None
    particle_angular_velocity: np.ndarray | None
    walls: dict[str, WallResult]
    bond_pairs: np.ndarray
    bond_intact: np.ndarray
    spec: Any
    cards: Any
    package_version: str
    time_step: float
    attrs: dict[str, Any]
    groups: dict[str, Group]
    #: per particle series ("position", ...): the largest |stored - computed| in the file, SI (0: exact),
    #: with the steps, scales and relative errors (`ParticlePrecision`)
    particle_precision: ParticlePrecision = field(default_factory=lambda: ParticlePrecision({}))

    @property
    def output_count(self) -> int:
        return len(self.time)


def _dataset(f: h5py.File, path: Path, name: str, shape: tuple[int | None, ...], load: bool = True):
    """Check that `name` exists with `shape` (None: any length) and return its data."""
    if name not in f:
        raise ResultsError(path, f"dataset /{name} is missing")
    ds = f[name]
    if not isinstance(ds, h5py.Dataset):
        raise ResultsError(path, f"/{name} is a group, expected a dataset")
    expected = "[" + ", ".join("*" if s is None else str(s) for s in shape) + "]"
    if len(ds.shape) != len(shape) or any(
        e is not None and e != a for e, a in zip(shape, ds.shape, strict=True)
    ):
        raise ResultsError(path, f"dataset /{name} has shape {list(ds.shape)}, expected {expected}")
    if ds.dtype.kind not in "biuf":  # every contract dataset holds numbers (or booleans)
        raise ResultsError(path, f"dataset /{name} holds {ds.dtype}, expected numbers")
    if not load:
        return None
    try:
        return ds[()]
    except (OSError, ValueError, RuntimeError) as exc:
        raise ResultsError(path, f"dataset /{name} cannot be read (damaged or truncated): {exc}") from None


def _read_group(group: h5py.Group) -> Group:
    out = Group(attrs=_get_attrs(group))
    for key, item in group.items():
        if isinstance(item, h5py.Group):
            out.groups[key] = _read_group(item)
        else:
            data = item[()]
            if item.dtype.kind == "O" or h5py.check_string_dtype(item.dtype) is not None:
                data = item.asstr()[()]
            out.arrays[key] = data
    return out


def read_results(path: str | Path, particles: bool = True) -> Results:
    """Open and validate a result file. particles=False skips loading the (large) particle time series.

    Raises `ResultsError` naming the file and what is damaged: not HDF5 or truncated, a newer schema
    version, an unfinished file, a missing attribute or dataset, or a dataset of the wrong shape."""
    path = Path(path)
    if not path.is_file():
        raise ResultsError(path, "no such result file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ResultsError(path, f"not a readable HDF5 file (truncated or damaged): {exc}") from None
    try:
        with f:
            return _read(f, path, particles)
    except ResultsError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise ResultsError(path, f"damaged file: {exc}") from None


def _read(f: h5py.File, path: Path, particles: bool) -> Results:
    attrs = _get_attrs(f)
    for key in ("schema_version", "spec", "cards", "package_version", "time_step"):
        if key not in attrs:
            raise ResultsError(path, f"attribute {key!r} is missing (not a workbench result file?)")
    try:
        version = int(attrs["schema_version"])
    except (TypeError, ValueError):
        raise ResultsError(
            path, f"attribute schema_version is {attrs['schema_version']!r}, not a whole number"
        ) from None
    if version < 1:
        raise ResultsError(
            path, f"schema version {version} is not one this workbench writes (1 to {SCHEMA_VERSION})"
        )
    if version > SCHEMA_VERSION:
        raise ResultsError(
            path,
            f"schema version {version} is newer than this workbench reads "
            f"({SCHEMA_VERSION}); upgrade transplanter-workbench",
        )
    try:
        time_step = float(attrs["time_step"])
    except (TypeError, ValueError):
        raise ResultsError(path, f"attribute time_step is {attrs['time_step']!r}, not a number") from None
    if not bool(attrs.get("complete", False)):
        raise ResultsError(path, "the run that wrote this file did not finish (attribute complete is false)")
    try:
        spec = json.loads(attrs["spec"])
        cards = json.loads(attrs["cards"])
    except (TypeError, json.JSONDecodeError) as exc:
        raise ResultsError(path, f"attribute spec or cards is not valid JSON: {exc}") from None
    time = _dataset(f, path, "time", (None,))
    t = len(time)
    step = _dataset(f, path, "step", (t,))
    radius = _dataset(f, path, "particles/radius", (None,))
    n = len(radius)
    mass = _dataset(f, path, "particles/mass", (n,))
    state = {key: _dataset(f, path, f"particles/{key}", (t, n, 3), load=particles) for key in PARTICLE_SERIES}
    # schema 1 stored the frames' values as they were; schema 2 states the error of each series
    series_attrs = {key: f[f"particles/{key}"].attrs for key in PARTICLE_SERIES}
    precision = ParticlePrecision(
        {key: float(a.get("max_error", 0.0)) for key, a in series_attrs.items()},
        quantum={key: float(a.get("quantum", 0.0)) for key, a in series_attrs.items()},
        scale={key: float(a["scale"]) for key, a in series_attrs.items() if "scale" in a},
        scales=attrs.get("particle_scales") if isinstance(attrs.get("particle_scales"), dict) else {},
        rule=attrs.get("quantum_rule", ""),
    )
    walls: dict[str, WallResult] = {}
    if "walls" not in f:
        raise ResultsError(path, "group /walls is missing")
    names = sorted(f["walls"], key=lambda k: int(f["walls"][k].attrs.get("index", 0)))
    for name in names:  # in the model's wall order
        base = f"walls/{name}"
        walls[name] = WallResult(
            force=_dataset(f, path, f"{base}/force", (t, 3)),
            torque=_dataset(f, path, f"{base}/torque", (t, 3)),
            impulse=_dataset(f, path, f"{base}/impulse", (t, 3)),
            peak_force=_dataset(f, path, f"{base}/peak_force", (t,)),
            peak_normal_force=_dataset(f, path, f"{base}/peak_normal_force", (t,)),
            triangle_impulse=(
                _dataset(f, path, f"{base}/triangle_impulse", (t, None, 3))
                if "triangle_impulse" in f[base]
                else None
            ),
        )
    pairs = _dataset(f, path, "bonds/pairs", (None, 2))
    intact = _dataset(f, path, "bonds/intact", (t, len(pairs)))
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= n):
        raise ResultsError(path, f"dataset /bonds/pairs holds particle indices outside 0..{n - 1}")
    groups = {
        key: _read_group(item)
        for key, item in f.items()
        if key not in RESERVED_GROUPS and isinstance(item, h5py.Group)
    }
    return Results(
        path=path,
        schema_version=version,
        time=time,
        step=step,
        particle_radius=radius,
        particle_mass=mass,
        particle_position=state["position"],
        particle_velocity=state["velocity"],
        particle_angular_velocity=state["angular_velocity"],
        walls=walls,
        bond_pairs=pairs,
        bond_intact=intact.astype(bool),
        spec=spec,
        cards=cards,
        package_version=str(attrs["package_version"]),
        time_step=time_step,
        attrs=attrs,
        groups=groups,
        particle_precision=precision,
    )
