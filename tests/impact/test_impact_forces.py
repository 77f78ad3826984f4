"""Per-triangle forces and pressures on a part add up to the part's total force at every output."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from workbench.impact.condition import PART_WALL, Condition, prepare, run_condition
from workbench.impact.metrics import impact_metrics, triangle_fields


def test_triangle_fields_by_hand():
    # two outputs 0.5 s apart; triangle 0 (area 2 m^2, normal +z) got (1, 0, -4) N s, triangle 1 (area
    # 1 m^2, normal +x) got (3, 0, 0) N s: mean forces (2, 0, -8) and (6, 0, 0) N, pressures 4 and 6 Pa
    time = np.array([0.0, 0.5])
    tri_imp = np.array([np.zeros((2, 3)), [[1.0, 0.0, -4.0], [3.0, 0.0, 0.0]]])
    normal = np.tile(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]), (2, 1, 1))
    area = np.tile([2.0, 1.0], (2, 1))
    wall_imp = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, -4.0]])
    f = triangle_fields(time, wall_imp, tri_imp, normal, area)
    np.testing.assert_allclose(f["triangle_force"][1], [[2.0, 0.0, -8.0], [6.0, 0.0, 0.0]])
    np.testing.assert_allclose(f["triangle_pressure"][1], [4.0, 6.0])
    np.testing.assert_allclose(f["wall_mean_force"][1], [8.0, 0.0, -8.0])
    np.testing.assert_allclose(f["triangle_force"][0], 0.0)


@pytest.fixture(scope="module")
def duckbill_run(tmp_path_factory):
    """A tilted coarse pot falling into a duckbill planter: contact on many triangles of both jaws."""
    from workbench.impact import parse_study

    study = parse_study(
        {
            "pot": {"particle_radius_mm": 2.5},
            "parts": [{"name": "duck", "sample": "duckbill_planter", "options": {"jaw_angle_deg": 4.0}}],
            "conditions": {"drop_height_mm": [300.0], "tilt_deg": [20.0]},
            "simulation": {"after_impact_ms": 8.0, "output_interval_ms": 0.2},
        }
    )
    cond = Condition("duck", 300.0, None, 20.0, (0.0, 0.0), 0.0, 0)
    pc = prepare(study.parts[0], study.pot, study.simulation, cond)
    out = tmp_path_factory.mktemp("forces") / "duck.h5"
    summary, arrays = run_condition(pc, out=out)
    return pc, summary, arrays, out


def test_triangle_forces_add_up_to_the_part_force_at_every_output(duckbill_run):
    pc, summary, arrays, out = duckbill_run
    tri = arrays["triangle_force"]  # (n_out, f, 3) N
    total = arrays["wall_mean_force"]  # (n_out, 3) N, from the engine's cumulative wall impulse
    loaded = np.count_nonzero(np.linalg.norm(tri, axis=2) > 0.0, axis=1)
    assert loaded.max() >= 3 and np.count_nonzero(loaded) >= 10  # a real, spread contact, not one triangle
    scale = np.linalg.norm(total, axis=1).max()
    # both sides are sums of the same per-step contact forces (float64), accumulated per triangle and
    # per wall: they differ by round-off only, ~1e-12 of the largest force; 1e-9 leaves room
    np.testing.assert_allclose(tri.sum(axis=1), total, rtol=0.0, atol=1e-9 * scale)
    # the per-step peak on the part is at least the interval mean (a maximum is not below a mean)
    assert np.all(arrays["wall_peak_force"] >= np.linalg.norm(total, axis=1) * (1 - 1e-9))
    assert summary["peak_force_N"] == pytest.approx(arrays["wall_peak_force"].max())


def test_result_file_holds_the_maps(duckbill_run):
    pc, summary, arrays, out = duckbill_run
    with h5py.File(out, "r") as f:
        tri_imp = f[f"walls/{PART_WALL}/triangle_impulse"][:]
        wall_imp = f[f"walls/{PART_WALL}/impulse"][:]
        # exact per-interval impulses: triangles add up to the wall's increment at every output
        np.testing.assert_allclose(
            tri_imp.sum(axis=1)[1:], np.diff(wall_imp, axis=0), rtol=0.0, atol=1e-9 * np.abs(wall_imp).max()
        )
        stored = f["impact/triangle_pressure"][:]
        # float32 storage: 1e-6 relative to the largest pressure
        np.testing.assert_allclose(
            stored, arrays["triangle_pressure"], rtol=0, atol=1e-6 * arrays["triangle_pressure"].max()
        )
        np.testing.assert_allclose(f["impact/maps/peak_pressure"][:], arrays["triangle_pressure"].max(axis=0))
        assert f["impact/faces"].shape == pc.part.faces.shape


def test_pressure_is_normal_force_over_area(duckbill_run):
    pc, summary, arrays, out = duckbill_run
    k = int(np.argmax(arrays["triangle_pressure"].max(axis=1)))  # the output of the largest pressure
    a, b, c = (pc.part.vertices[pc.part.faces[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / (2 * area)[:, None]
    force = arrays["triangle_impulse"][k] / (arrays["time"][k] - arrays["time"][k - 1])
    expected = np.abs(np.einsum("fi,fi->f", force, normal)) / area
    np.testing.assert_allclose(arrays["triangle_pressure"][k], expected, rtol=1e-9, atol=0)
    assert summary["max_pressure_Pa"] == pytest.approx(expected.max(), rel=1e-9)


def test_metrics_follow_their_definitions(duckbill_run):
    pc, summary, arrays, out = duckbill_run
    m = impact_metrics(arrays)
    assert m["impulse_Ns"] == pytest.approx(np.linalg.norm(arrays["wall_impulse"][-1]))
    # the speed when the pot leaves the part: at the output that ends the first contact (or the end)
    on = arrays["wall_peak_force"] > 0.0
    first = int(np.argmax(on))
    rest = on[first:]
    leave = first + (len(rest) - 1 if rest.all() else int(np.argmin(rest)) - 1)
    assert m["contact_until_end"] == bool(rest.all())
    assert m["exit_speed_m_s"] == pytest.approx(np.linalg.norm(arrays["com_velocity"][leave]))
    # the pot's axis from the best-fit rotation of its spheres: at the start it is the condition's tilt
    assert summary["release_tilt_deg"] == pytest.approx(20.0, abs=1e-6)
    np.testing.assert_allclose(np.linalg.norm(arrays["pot_axis"], axis=1), 1.0, rtol=1e-12)
    # 8 ms is far too short for the pot to come to rest: flagged, no final tilt or rest offset
    assert summary["settled"] is False and summary["final_tilt_deg"] is None
    assert summary["rest_offset_m"] is None and summary["tilt_at_end_deg"] >= 0.0
    with h5py.File(out, "r") as f:
        np.testing.assert_allclose(f["impact/pot_axis"][:], arrays["pot_axis"])
    assert 0.0 < m["mean_force_N"] <= m["peak_force_N"]
    assert m["contact_duration_s"] > 0.0
    assert 0.0 <= summary["bonds_broken_fraction"] <= 1.0


def test_damage_by_height_by_hand():
    from workbench.impact.metrics import damage

    # a column of 4 spheres 10 mm apart in a 30 mm pot: bonds at mid-heights 5, 15, 25 mm, one per third
    body = np.array([[0.0, 0.0, z] for z in (0.0, 0.010, 0.020, 0.030)])
    pairs = np.array([[0, 1], [1, 2], [2, 3]])
    d = damage(pairs, np.array([False, True, True]), body, height=0.030)
    assert d["damage_by_height"] == {"bottom": 1.0, "middle": 0.0, "top": 0.0}
    assert d["bonds_broken_fraction"] == pytest.approx(1 / 3)
    np.testing.assert_allclose(d["damage_centroid_mm"], [0.0, 0.0, 5.0])
    assert damage(np.zeros((0, 2), int), np.zeros(0, bool), body, 0.03)["bonds_broken_fraction"] == 0.0
