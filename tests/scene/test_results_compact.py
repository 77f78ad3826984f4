"""Result files on disk: the compact layout (particle series rounded to steps that follow the scene,
float32 where that is exact, shuffle + gzip, chunks of outputs x particles), lossless float64 and bond
series, `full` storage, files of schema 1 and of the fixed steps, and damaged compressed data (no engine
needed)."""

from __future__ import annotations

import gzip
import shutil
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from workbench.results import (
    CHUNK_PARTICLES,
    CHUNK_ROWS,
    QUANTUM_RULE,
    SCHEMA_VERSION,
    ResultsError,
    ResultWriter,
    read_results,
)

DATA = Path(__file__).parent / "data"
SERIES = ("position", "velocity", "angular_velocity")
WALL_SERIES = ("force", "torque", "impulse", "peak_force", "peak_normal_force")


def _model(n: int, m: int):
    rng = np.random.default_rng(0)
    return SimpleNamespace(
        particle_radius=rng.uniform(0.5e-3, 1.5e-3, n),
        particle_mass=rng.uniform(1e-6, 1e-5, n),
        bond_pairs=np.stack([np.arange(m) % n, (np.arange(m) + 1) % n], axis=1),
        wall_names=["plate", "jaw"],
    )


def _frames(n: int, m: int, count: int, seed: int = 1):
    """Engine-like frames: float64 states with every mantissa bit in use (a pot 5 cm across moving at m/s,
    spinning at hundreds of rad/s), wall series with NaN for the mesh's normal force and a negative zero."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        force = rng.normal(size=(2, 3)) * 20.0
        force[1, 0] = -0.0
        out.append(
            SimpleNamespace(
                time=k * 1e-4,
                step=k * 7,
                particle_position=rng.uniform(-0.03, 0.07, (n, 3)),
                particle_velocity=rng.normal(0.0, 2.0, (n, 3)),
                particle_angular_velocity=rng.normal(0.0, 300.0, (n, 3)),
                wall_names=["plate", "jaw"],
                wall_force=force,
                wall_torque=rng.normal(size=(2, 3)),
                wall_impulse=rng.normal(size=(2, 3)) * 1e-3,
                wall_peak_force=rng.uniform(0.0, 30.0, 2),
                wall_peak_normal_force=np.array([rng.uniform(0.0, 30.0), np.nan]),
                bond_intact=rng.uniform(size=m) > 0.1 * k / count,
                triangle_impulse={"jaw": rng.normal(size=(6, 3)) * 1e-5},
            )
        )
    return out


DT = 1e-6  # s, the time step the test files state


def _expected_quanta(radius, frame, dt=DT, accel=0.0, diagonal=0.0):
    """The rule of the module docstring, by hand: V the fastest initial speed, surface speed or free fall
    sqrt(2 a L) (at least 1 mm/s); steps the largest powers of two <= 2^-6 min(R, V dt), 2^-14 V and
    2^-10 V / R. Returns (steps, scales)."""
    speed = max(
        np.linalg.norm(frame.particle_velocity, axis=1).max(),
        (np.linalg.norm(frame.particle_angular_velocity, axis=1) * radius).max(),
        np.sqrt(2 * accel * max(diagonal, 2 * radius.max())),
        1e-3,
    )
    scales = {
        "position": min(radius.min(), speed * dt),
        "velocity": speed,
        "angular_velocity": speed / radius.min(),
    }
    fractions = {"position": 2.0**-6, "velocity": 2.0**-14, "angular_velocity": 2.0**-10}
    steps = {k: 2.0 ** np.floor(np.log2(fractions[k] * scales[k])) for k in SERIES}
    return steps, scales


def _write(path, frames, n, m, **kw):
    with ResultWriter(path, _model(n, m), {"spec": 1}, [], time_step=DT, triangle_impulse=True, **kw) as w:
        for f in frames:
            w.on_output(f)
        w.add_group("drop", {"normal_force": np.array([f.wall_force[0, 2] for f in frames])})
    return path


def _bits(a: np.ndarray) -> np.ndarray:
    """The raw bytes of an array, so NaN payloads and the sign of zero count too."""
    return np.ascontiguousarray(a).view(np.uint8)


N, M, COUNT = 1500, 2000, 40  # more particles than one chunk holds, more outputs than one chunk row


@pytest.fixture(scope="module")
def frames():
    return _frames(N, M, COUNT)


@pytest.fixture(scope="module")
def compact_file(tmp_path_factory, frames):
    return _write(tmp_path_factory.mktemp("compact") / "run.h5", frames, N, M, compact=True)


def test_compact_layout(compact_file, frames):
    steps, scales = _expected_quanta(_model(N, M).particle_radius, frames[0])
    with h5py.File(compact_file) as f:
        assert f.attrs["schema_version"] == SCHEMA_VERSION == 2
        assert f.attrs["particle_storage"] == "compact"
        for key in SERIES:
            ds = f[f"particles/{key}"]
            assert ds.shape == (COUNT, N, 3) and ds.dtype == np.float32
            assert ds.compression == "gzip" and ds.shuffle and ds.fletcher32
            assert ds.chunks == (CHUNK_ROWS, CHUNK_PARTICLES, 3) == (32, 1024, 3)
            assert ds.attrs["quantum"] == steps[key]
            assert ds.attrs["scale"] == pytest.approx(scales[key], rel=1e-12)
            assert 0.0 < ds.attrs["max_error"] <= 0.5 * steps[key]
            assert ds.attrs["relative_error"] == pytest.approx(ds.attrs["max_error"] / scales[key], rel=1e-12)
            assert "float32, rounded to multiples of" in ds.attrs["precision"]
            assert " of " in ds.attrs["precision"] and "largest error" in ds.attrs["precision"]
        assert f.attrs["quantum_rule"] == QUANTUM_RULE
        # everything else is compressed too, and keeps its exact type
        for name in ("time", "step", "walls/plate/force", "walls/jaw/triangle_impulse", "bonds/intact"):
            assert f[name].compression == "gzip" and f[name].shuffle, name
        assert f["walls/plate/force"].dtype == np.float64 and f["bonds/intact"].dtype == np.bool_
        assert f["bonds/pairs"].compression == "gzip" and f["drop/normal_force"].compression == "gzip"


def test_compact_values_are_the_computed_ones_rounded_to_the_stated_quantum(compact_file, frames):
    r = read_results(compact_file)
    steps, scales = _expected_quanta(_model(N, M).particle_radius, frames[0])
    assert r.particle_precision == pytest.approx({k: 0.5 * steps[k] for k in SERIES}, rel=1e-3)
    assert r.particle_precision.quantum == steps and r.particle_precision.rule == QUANTUM_RULE
    assert r.particle_precision.scales["speed"] == pytest.approx(scales["velocity"], rel=1e-12)
    # the realised precision as a fraction of the scales: about half a step, at most 2^-7, 2^-15, 2^-11
    for key, bound in (("position", 2.0**-7), ("velocity", 2.0**-15), ("angular_velocity", 2.0**-11)):
        assert 0.25 * bound < r.particle_precision.relative[key] <= bound
    for key in SERIES:
        q = steps[key]
        stored = getattr(r, f"particle_{key}")
        computed = np.stack([getattr(f, f"particle_{key}") for f in frames])
        assert stored.dtype == np.float32
        # multiples of the quantum (power of two) are exact in float32 at these magnitudes
        np.testing.assert_array_equal(stored, np.round(computed / q) * q)
        error = np.abs(stored - computed).max()
        assert error <= 0.5 * q and error == r.particle_precision[key]


@pytest.mark.parametrize("compact", [True, False])
def test_float64_series_read_back_bit_identical(tmp_path, frames, compact):
    r = read_results(_write(tmp_path / "run.h5", frames, N, M, compact=compact))
    model = _model(N, M)
    assert _bits(r.time).tobytes() == _bits(np.array([f.time for f in frames])).tobytes()
    np.testing.assert_array_equal(r.step, [f.step for f in frames])
    for got, want in ((r.particle_radius, model.particle_radius), (r.particle_mass, model.particle_mass)):
        assert got.dtype == np.float64 and _bits(got).tobytes() == _bits(want).tobytes()
    for w, name in enumerate(["plate", "jaw"]):
        for key in WALL_SERIES:
            got = getattr(r.walls[name], key)
            want = np.stack([getattr(f, f"wall_{key}")[w] for f in frames])
            assert got.dtype == np.float64 and _bits(got).tobytes() == _bits(want).tobytes(), (name, key)
    tri = np.stack([f.triangle_impulse["jaw"] for f in frames])
    assert _bits(r.walls["jaw"].triangle_impulse).tobytes() == _bits(tri).tobytes()
    assert np.signbit(r.walls["jaw"].force[:, 0]).all()  # -0.0 stays -0.0
    np.testing.assert_array_equal(r.bond_intact, [f.bond_intact for f in frames])
    np.testing.assert_array_equal(r.bond_pairs, model.bond_pairs)
    assert not r.bond_intact.all() and r.bond_intact.dtype == bool
    if not compact:  # full: the particle series too, float64 and compressed
        assert r.attrs["particle_storage"] == "full"
        for key in SERIES:
            got = getattr(r, f"particle_{key}")
            want = np.stack([getattr(f, f"particle_{key}") for f in frames])
            assert got.dtype == np.float64 and _bits(got).tobytes() == _bits(want).tobytes()
            assert r.particle_precision[key] == 0.0
        with h5py.File(r.path) as f:
            ds = f["particles/position"]
            assert ds.compression == "gzip" and ds.shuffle and ds.attrs["quantum"] == 0.0
            assert ds.attrs["precision"] == "float64, as computed (not rounded)"


def test_compact_keeps_float32_input_as_it_is(tmp_path):
    frames = _frames(5, 4, 3)
    for f in frames:
        for key in SERIES:
            setattr(f, f"particle_{key}", getattr(f, f"particle_{key}").astype(np.float32))
    r = read_results(_write(tmp_path / "run.h5", frames, 5, 4, compact=True))
    np.testing.assert_array_equal(r.particle_velocity, [f.particle_velocity for f in frames])
    assert r.particle_precision == {k: 0.0 for k in SERIES}


def test_rows_reach_the_disk_in_whole_chunks(tmp_path, frames):
    """Each chunk of a particle series is written (and compressed) once: as many stored chunks as the
    shape needs, and every row present after close."""
    path = _write(tmp_path / "run.h5", frames[:33], N, M, compact=True)
    with h5py.File(path) as f:
        ds = f["particles/position"]
        assert ds.shape[0] == 33 and ds.id.get_num_chunks() == 2 * 2  # 2 output blocks x 2 particle blocks
    r = read_results(path)
    assert r.output_count == 33 and np.isfinite(r.particle_position).all()


def test_small_scenes_get_small_chunks(tmp_path):
    path = _write(tmp_path / "run.h5", _frames(3, 0, 2), 3, 0, compact=True)
    with h5py.File(path) as f:
        assert f["particles/velocity"].chunks == (CHUNK_ROWS, 3, 3)
    r = read_results(path)
    assert r.bond_intact.shape == (2, 0) and r.particle_velocity.shape == (2, 3, 3)


def test_steps_follow_the_scene(tmp_path):
    """Slower particles get finer velocity steps; a free particle under an external force gets the
    free-fall speed across the scene; the smallest radius sets the angular step."""
    frames = _frames(5, 4, 3)
    model = _model(5, 4)
    base = read_results(_write(tmp_path / "base.h5", frames, 5, 4, compact=True)).particle_precision
    for f in frames:
        f.particle_velocity = f.particle_velocity / 8
        f.particle_angular_velocity = f.particle_angular_velocity / 8
    slow = read_results(_write(tmp_path / "slow.h5", frames, 5, 4, compact=True)).particle_precision
    assert slow.scales["speed"] == pytest.approx(base.scales["speed"] / 8, rel=1e-12)
    for key in SERIES:
        assert slow.quantum[key] == base.quantum[key] / 8
    # at rest under gravity: V = sqrt(2 g L), L the diagonal of the box around the particles
    rest = SimpleNamespace(
        **vars(model),
        initial_position=frames[0].particle_position,
        initial_velocity=np.zeros((5, 3)),
        initial_angular_velocity=np.zeros((5, 3)),
        external_force=model.particle_mass[:, None] * [0.0, 0.0, -9.81],
        particle_kinematic=np.zeros(5, bool),
    )
    path = tmp_path / "rest.h5"
    with ResultWriter(path, rest, "{}", "[]", time_step=DT, compact=True) as w:
        for f in frames:
            w.on_output(f)
    x0 = frames[0].particle_position
    diagonal = np.linalg.norm(x0.max(axis=0) - x0.min(axis=0))
    still = SimpleNamespace(particle_velocity=np.zeros((5, 3)), particle_angular_velocity=np.zeros((5, 3)))
    steps, scales = _expected_quanta(model.particle_radius, still, accel=9.81, diagonal=diagonal)
    r = read_results(path)
    assert r.particle_precision.scales["speed"] == pytest.approx(np.sqrt(2 * 9.81 * diagonal), rel=1e-12)
    assert r.particle_precision.quantum == steps


def test_far_positions_fall_back_to_float64_exactly_rounded(tmp_path):
    """Positions 40 m from the origin at a step of 2^-26 m would need 30 bits: float32 cannot hold them,
    so the series is float64, still the exact multiples of the step."""
    frames = _frames(5, 4, 3)
    for f in frames:
        f.particle_position = f.particle_position + 40.0
        f.particle_velocity = f.particle_velocity * 1e-3
    r = read_results(_write(tmp_path / "far.h5", frames, 5, 4, compact=True))
    q = r.particle_precision.quantum["position"]
    assert q < 40.0 / 2**24 and r.particle_position.dtype == np.float64
    computed = np.stack([f.particle_position for f in frames])
    np.testing.assert_array_equal(r.particle_position, np.round(computed / q) * q)
    assert 0 < r.particle_precision["position"] <= 0.5 * q
    assert r.particle_velocity.dtype == np.float32  # the other series still fit
    with h5py.File(r.path) as f:
        assert f["particles/position"].attrs["precision"].startswith("float64, rounded to multiples of")


def test_reads_a_schema_2_file_of_the_fixed_steps(tmp_path, frames):
    """Files written before the steps followed the scene (2^-18 m, 2^-7 m/s, 4 rad/s; no scale
    attributes) read as they are, with their stated errors."""
    fixed = {"position": 2.0**-18, "velocity": 2.0**-7, "angular_velocity": 4.0}
    path = _write(tmp_path / "old.h5", frames[:3], N, M, compact=False)
    with h5py.File(path, "r+") as f:
        f.attrs["particle_storage"] = "compact"
        for key, q in fixed.items():
            values = np.round(f[f"particles/{key}"][()] / q) * q
            del f[f"particles/{key}"]
            ds = f.create_dataset(f"particles/{key}", data=values.astype(np.float32), compression="gzip")
            ds.attrs.update({"quantum": q, "max_error": q / 2, "precision": "float32, rounded"})
    r = read_results(path)
    assert r.schema_version == 2 and r.particle_position.dtype == np.float32
    assert r.particle_precision == {k: q / 2 for k, q in fixed.items()}
    assert r.particle_precision.quantum == fixed and r.particle_precision.scale == {}
    assert r.particle_precision.relative == {} and r.particle_precision.rule == ""


# -------------------------------------------------------------------------------------- schema 1 files


def _v1_model():
    return SimpleNamespace(
        particle_radius=np.array([1e-3, 1e-3, 2e-3]),
        particle_mass=np.array([1.0, 1.0, 8.0]) * 1e-6,
        bond_pairs=np.array([[0, 1], [1, 2]]),
    )


def _v1_frames():
    """The frames that tests/scene/data/results_v1.h5.gz holds: written by the schema-1 ResultWriter
    (commit 6ed3515: float64 particle series, no compression) from exactly these values."""
    rng = np.random.default_rng(11)
    out = []
    for k in range(4):
        out.append(
            SimpleNamespace(
                time=k * 1e-3,
                step=k * 50,
                particle_position=rng.normal(size=(3, 3)),
                particle_velocity=rng.normal(size=(3, 3)),
                particle_angular_velocity=rng.normal(size=(3, 3)),
                wall_force=rng.normal(size=(1, 3)),
                wall_torque=rng.normal(size=(1, 3)),
                wall_impulse=rng.normal(size=(1, 3)),
                wall_peak_force=rng.uniform(size=1),
                wall_peak_normal_force=rng.uniform(size=1),
                bond_intact=np.array([True, k < 2]),
            )
        )
    return out


@pytest.fixture
def v1_file(tmp_path):
    path = tmp_path / "results_v1.h5"
    with gzip.open(DATA / "results_v1.h5.gz") as src, open(path, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return path


def test_reads_a_schema_1_file(v1_file):
    with h5py.File(v1_file) as f:  # the old layout: no compression, no precision attributes
        assert f.attrs["schema_version"] == 1 and "particle_storage" not in f.attrs
        assert f["particles/position"].compression is None and "quantum" not in f["particles/position"].attrs
    r = read_results(v1_file)
    frames = _v1_frames()
    assert r.schema_version == 1 and r.output_count == 4 and r.attrs["study"] == "v1"
    assert r.spec == {"simulation": {"duration": 4e-3}} and r.time_step == 2e-5
    assert r.particle_precision == {k: 0.0 for k in SERIES}
    np.testing.assert_array_equal(r.time, [f.time for f in frames])
    np.testing.assert_array_equal(r.step, [f.step for f in frames])
    for key in SERIES:
        got = getattr(r, f"particle_{key}")
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, [getattr(f, f"particle_{key}") for f in frames])
    for key in WALL_SERIES:
        want = [getattr(f, f"wall_{key}")[0] for f in frames]
        np.testing.assert_array_equal(getattr(r.walls["plate"], key), want)
    np.testing.assert_array_equal(r.particle_radius, _v1_model().particle_radius)
    np.testing.assert_array_equal(r.bond_pairs, _v1_model().bond_pairs)
    np.testing.assert_array_equal(r.bond_intact[:, 1], [True, True, False, False])
    assert r.groups["summary"].attrs == {"json": "{}"}


# ------------------------------------------------------------------------------------------ damage


def _flip_chunk_bytes(path: Path, dataset: str) -> None:
    """Overwrite bytes in the middle of the dataset's first stored chunk, on disk."""
    with h5py.File(path) as f:
        info = f[dataset].id.get_chunk_info(0)
    with open(path, "r+b") as handle:
        handle.seek(info.byte_offset + info.size // 2)
        handle.write(b"\xa5" * 16)


@pytest.mark.parametrize("dataset", ["particles/position", "walls/plate/impulse", "bonds/intact"])
def test_damaged_compressed_chunk_is_named(tmp_path, compact_file, dataset):
    path = tmp_path / "bad.h5"
    shutil.copy(compact_file, path)
    _flip_chunk_bytes(path, dataset)
    with pytest.raises(ResultsError, match=f"dataset /{dataset} cannot be read") as info:
        read_results(path)
    assert str(path) in str(info.value)


def test_unreadable_schema_version_is_named(tmp_path, compact_file):
    for value, message in ((0, "not one this workbench writes"), ("two", "not a whole number")):
        path = tmp_path / "bad.h5"
        shutil.copy(compact_file, path)
        with h5py.File(path, "r+") as f:
            f.attrs["schema_version"] = value
        with pytest.raises(ResultsError, match=message):
            read_results(path)


# ---------------------------------------------------------------------------------------- workbench run


def test_workbench_run_writes_compact_files_and_full_ones_with_full(tmp_path):
    from click.testing import CliRunner
    from scene_helpers import spec_data, write_spec

    from workbench.cli.run import run
    from workbench.recording import entity_paths

    spec = write_spec(tmp_path, spec_data())
    files = {}
    for name, extra in (("compact", []), ("full", ["--full"])):
        out, rrd = tmp_path / f"{name}.h5", tmp_path / f"{name}.rrd"
        result = CliRunner().invoke(run, [str(spec), "--out", str(out), "--rrd", str(rrd), *extra])
        assert result.exit_code == 0, result.output
        files[name] = read_results(out)
        assert "/world/particles" in entity_paths(rrd)
    compact, full = files["compact"], files["full"]
    assert compact.attrs["particle_storage"] == "compact" and full.attrs["particle_storage"] == "full"
    assert compact.particle_position.dtype == np.float32 and full.particle_position.dtype == np.float64
    for key in SERIES:
        q = compact.particle_precision.quantum[key]
        scale = compact.particle_precision.scale[key]
        fraction = {"position": 2.0**-6, "velocity": 2.0**-14, "angular_velocity": 2.0**-10}[key]
        assert q == 2.0 ** np.round(np.log2(q)) and fraction * scale / 2 < q <= fraction * scale
        exact = getattr(full, f"particle_{key}")
        np.testing.assert_array_equal(getattr(compact, f"particle_{key}"), np.round(exact / q) * q)
        assert compact.particle_precision[key] <= 0.5 * q and full.particle_precision[key] == 0.0
    # the same run: everything but the particle series is identical
    np.testing.assert_array_equal(compact.time, full.time)
    for key in WALL_SERIES:
        np.testing.assert_array_equal(getattr(compact.walls["plate"], key), getattr(full.walls["plate"], key))
