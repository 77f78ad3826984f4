"""Rerun recordings stay small: particles and bonds on a stride sized by the particle budget (and the last
output), wall forces at every output, radii logged once (static), float32 positions, 8-bit colours."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import rerun.chunk as rrc

from workbench.recording import (
    PARTICLE_BUDGET_BYTES,
    RerunRecorder,
    frame_bytes,
    output_count,
    particle_stride,
)


def test_stride_keeps_the_particle_frames_within_the_budget():
    for n, m, outputs in ((7641, 21544, 303), (5294, 14777, 353), (418, 1000, 123), (2, 0, 11)):
        every = particle_stride(outputs, n, m)
        frames = math.ceil(outputs / every)
        assert frames * frame_bytes(n, m) <= PARTICLE_BUDGET_BYTES
        # the smallest such stride: one less would overflow the budget (or it is already every output)
        assert every == 1 or math.ceil(outputs / (every - 1)) * frame_bytes(n, m) > PARTICLE_BUDGET_BYTES
    assert particle_stride(303, 7641, 21544) > particle_stride(303, 5294, 14777)  # it follows the size
    assert particle_stride(11, 2) == 1  # small scenes keep every output
    assert particle_stride(100, 10**7, budget_bytes=1000) == 100  # one frame when one exceeds the budget
    assert output_count(0.0352, 1e-4) == 353 and output_count(0.02, 0.002) == 11


def _frames(n: int, m: int, count: int):
    rng = np.random.default_rng(3)
    return [
        SimpleNamespace(
            time=k * 1e-4,
            particle_position=rng.normal(size=(n, 3)) * 0.01,
            particle_velocity=rng.normal(size=(n, 3)),
            bond_intact=np.arange(m) >= k,  # one more bond breaks at each output
            bond_stress_ratio=rng.uniform(size=m),
            wall_names=["plate"],
            wall_force=rng.normal(size=(1, 3)),
        )
        for k in range(count)
    ]


def _chunks(path):
    """entity path -> list of (is_static, record batch) of the recording store."""
    out: dict[str, list] = {}
    for chunk in rrc.RrdReader(path).stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append((chunk.is_static, chunk.to_record_batch()))
    return out


def _rows(chunks, entity, column, static=False):
    """The values logged in one component column, one entry per row."""
    rows = []
    for is_static, batch in chunks.get(entity, []):
        if is_static == static and column in batch.schema.names:
            rows.extend(batch.column(column).to_pylist())
    return rows


@pytest.mark.parametrize("every", [None, 4])
def test_recording_layout(tmp_path, every):
    n, m, count = 50, 30, 23
    radius = np.linspace(1e-3, 2e-3, n)
    pairs = np.stack([np.arange(m), np.arange(m) + 1], axis=1)
    budget = 5 * frame_bytes(n, m)  # five particle frames' worth
    rec = RerunRecorder(
        tmp_path / "r.rrd",
        particle_radius=radius,
        bond_pairs=pairs,
        speed_max=3.0,
        every=every,
        output_count=count,
        budget_bytes=budget,
    )
    expected_every = every or particle_stride(count, n, m, budget)
    assert rec.every == expected_every == (4 if every else 5)
    frames = _frames(n, m, count)
    for f in frames:
        rec.on_output(f)
    rec.close()
    chunks = _chunks(tmp_path / "r.rrd")
    # wall forces: every output
    assert len(_rows(chunks, "/walls/plate/force", "Scalars:scalars")) == count
    # particles: on the stride, plus the last output
    logged = list(range(0, count, expected_every))
    if logged[-1] != count - 1:
        logged.append(count - 1)
    assert rec.frame_indices(count).tolist() == logged
    positions = _rows(chunks, "/world/particles", "Points3D:positions")
    assert len(positions) == len(logged)
    np.testing.assert_array_equal(
        np.array(positions[-1]), frames[-1].particle_position.astype(np.float32)
    )
    # radii once, static, and never per frame
    static_radii = _rows(chunks, "/world/particles", "Points3D:radii", static=True)
    assert len(static_radii) == 1
    np.testing.assert_array_equal(static_radii[0], radius.astype(np.float32))
    assert _rows(chunks, "/world/particles", "Points3D:radii") == []
    for is_static, batch in chunks["/world/particles"]:
        if not is_static:
            assert str(batch.schema.field("Points3D:positions").type.value_type.value_type) == "float"
            assert "uint32" in str(batch.schema.field("Points3D:colors").type)  # packed RGBA8
    # bonds on the same stride; their radii static too
    intact = _rows(chunks, "/world/bonds/intact", "LineStrips3D:strips")
    broken = _rows(chunks, "/world/bonds/broken", "LineStrips3D:strips")
    assert len(intact) == len(broken) == len(logged)
    assert [len(s) for s in broken] == [min(k, m) for k in logged]
    assert _rows(chunks, "/world/bonds/intact", "LineStrips3D:radii") == []
    assert len(_rows(chunks, "/world/bonds/intact", "LineStrips3D:radii", static=True)) == 1


def test_without_an_output_count_every_output_is_recorded(tmp_path):
    rec = RerunRecorder(tmp_path / "r.rrd", particle_radius=np.full(4, 1e-3))
    assert rec.every == 1
    rec.abort()
    with pytest.raises(ValueError, match="every must be >= 1"):
        RerunRecorder(tmp_path / "r.rrd", particle_radius=np.full(4, 1e-3), every=0)
