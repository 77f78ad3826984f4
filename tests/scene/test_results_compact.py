"""Result files on disk: the compact layout (float32 particle series to a stated precision, shuffle + gzip,
chunks of outputs x particles), lossless float64 and bond series, `full` storage, files of schema 1, and
damaged compressed data (no engine needed)."""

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
    COMPACT_QUANTUM,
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


def _write(path, frames, n, m, **kw):
    with ResultWriter(path, _model(n, m), {"spec": 1}, [], time_step=1e-6, triangle_impulse=True, **kw) as w:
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


def test_compact_layout(compact_file):
    with h5py.File(compact_file) as f:
        assert f.attrs["schema_version"] == SCHEMA_VERSION == 2
        assert f.attrs["particle_storage"] == "compact"
        for key in SERIES:
            ds = f[f"particles/{key}"]
            assert ds.shape == (COUNT, N, 3) and ds.dtype == np.float32
            assert ds.compression == "gzip" and ds.shuffle and ds.fletcher32
            assert ds.chunks == (CHUNK_ROWS, CHUNK_PARTICLES, 3) == (32, 1024, 3)
            assert ds.attrs["quantum"] == COMPACT_QUANTUM[key]
            assert 0.0 < ds.attrs["max_error"] <= 0.5 * COMPACT_QUANTUM[key]
            assert "float32, rounded to multiples of" in ds.attrs["precision"]
        # everything else is compressed too, and keeps its exact type
        for name in ("time", "step", "walls/plate/force", "walls/jaw/triangle_impulse", "bonds/intact"):
            assert f[name].compression == "gzip" and f[name].shuffle, name
        assert f["walls/plate/force"].dtype == np.float64 and f["bonds/intact"].dtype == np.bool_
        assert f["bonds/pairs"].compression == "gzip" and f["drop/normal_force"].compression == "gzip"


def test_compact_values_are_the_computed_ones_rounded_to_the_stated_quantum(compact_file, frames):
    r = read_results(compact_file)
    assert r.particle_precision == pytest.approx({k: 0.5 * COMPACT_QUANTUM[k] for k in SERIES}, rel=1e-3)
    for key in SERIES:
        q = COMPACT_QUANTUM[key]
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
        q = COMPACT_QUANTUM[key]
        exact = getattr(full, f"particle_{key}")
        np.testing.assert_array_equal(getattr(compact, f"particle_{key}"), np.round(exact / q) * q)
        assert compact.particle_precision[key] <= 0.5 * q and full.particle_precision[key] == 0.0
    # the same run: everything but the particle series is identical
    np.testing.assert_array_equal(compact.time, full.time)
    for key in WALL_SERIES:
        np.testing.assert_array_equal(getattr(compact.walls["plate"], key), getattr(full.walls["plate"], key))
