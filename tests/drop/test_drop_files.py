"""The drop's files: compact by default (float32 particle series to the stated precision, compressed and
chunked; the recording's particles on the budget stride), everything kept with ``full``."""

from __future__ import annotations

import h5py
import numpy as np
import rerun.chunk as rrc

from workbench.drop import DropConfig, run_drop
from workbench.recording import particle_stride
from workbench.results import CHUNK_PARTICLES, CHUNK_ROWS, compact_quanta, read_results

SERIES = ("position", "velocity", "angular_velocity")


def _rows(path, entity: str) -> int:
    """Temporal rows logged at one entity of a recording."""
    chunks = rrc.RrdReader(path).stream().to_chunks()
    return sum(c.num_rows for c in chunks if c.entity_path == entity and not c.is_static)


def test_default_drop_writes_the_compact_layout(coarse_drop):
    result, out, rrd = coarse_drop
    s = result.summary
    n = s["particle_count"]
    with h5py.File(out) as f:
        assert f.attrs["particle_storage"] == "compact"
        outputs = f["time"].shape[0]
        for key in SERIES:
            ds = f[f"particles/{key}"]
            assert ds.dtype == np.float32 and ds.compression == "gzip" and ds.shuffle
            assert ds.chunks == (CHUNK_ROWS, min(n, CHUNK_PARTICLES), 3)
            q = compact_quanta(read_results(out, particles=False).particle_precision.scales)[key]
            assert ds.attrs["quantum"] == q and ds.attrs["max_error"] <= 0.5 * q
        for name in ("walls/plate/force", "walls/plate/impulse", "walls/plate/peak_normal_force"):
            assert f[name].dtype == np.float64 and f[name].compression == "gzip"
        assert f["bonds/intact"].dtype == np.bool_
    every = particle_stride(outputs, n, s["bond_count"])
    assert _rows(rrd, "/walls/plate/force") == outputs
    particle_rows = _rows(rrd, "/world/particles")
    assert particle_rows == len(range(0, outputs, every)) + ((outputs - 1) % every != 0)


def test_full_drop_keeps_float64_and_every_output(tmp_path, coarse_drop):
    compact = read_results(coarse_drop[1])
    config = DropConfig.model_validate({**compact.spec["config"], "full": True})  # the same drop, full
    out, rrd = tmp_path / "full.h5", tmp_path / "full.rrd"
    run_drop(config, device="cpu", out=out, rrd=rrd, progress=False)
    full = read_results(out)
    assert full.attrs["particle_storage"] == "full" and full.particle_velocity.dtype == np.float64
    assert full.particle_precision == {k: 0.0 for k in SERIES}
    # the same drop (bit for bit on the CPU): the compact file is the full one rounded
    for key in SERIES:
        q = compact.particle_precision.quantum[key]
        np.testing.assert_array_equal(
            getattr(compact, f"particle_{key}"), np.round(getattr(full, f"particle_{key}") / q) * q
        )
    np.testing.assert_array_equal(compact.walls["plate"].impulse, full.walls["plate"].impulse)
    assert _rows(rrd, "/world/particles") == _rows(rrd, "/walls/plate/force") == full.output_count
