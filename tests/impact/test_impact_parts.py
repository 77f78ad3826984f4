"""Parts from mesh files with units and pose, moving parts, and thrown (velocity-vector) pots."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.impact import parse_study, run_study
from workbench.impact.condition import Condition, prepare, run_condition


def test_mesh_file_in_mm_with_a_pose_equals_the_sample_part(tmp_path, small_study):
    from geometry import save_stl
    from geometry.parts import plate

    save_stl(plate().meshes["plate"], tmp_path / "plate.stl", units="mm")
    # the file part is moved 40 mm along x and 25 mm down by its pose; its aim (the top centre of its
    # bounding box) moves with it, so the drop is the same physics, translated
    study = parse_study(
        small_study(
            parts=[
                {"name": "sample", "sample": "plate"},
                {
                    "name": "file",
                    "file": "plate.stl",
                    "units": "mm",
                    "pose": {"translation_mm": [40.0, 0.0, -25.0]},
                },
            ],
            conditions={"drop_height_mm": [250.0]},
            simulation={"after_impact_ms": 8.0, "output_interval_ms": 0.2},
        ),
        tmp_path,
    )
    rows = run_study(study, tmp_path / "out", workers=1, progress=False).rows
    sample, file = rows
    assert file["triangle_count"] == sample["triangle_count"] == 12
    # straight down onto a level plate: only round-off differs (STL stores float32 millimetres, the
    # translation changes the coordinates' round-off). The card's gapped pot amplifies it more than the
    # touching lattice did (1e-6): its gaps close at round-off-dependent steps; measured 1.0e-4 relative
    # on the impulse, asserted 1e-3 (a different part or condition moves these by percents)
    assert file["peak_force_N"] == pytest.approx(sample["peak_force_N"], rel=1e-3)
    assert file["impulse_Ns"] == pytest.approx(sample["impulse_Ns"], rel=1e-3)


def test_moving_jaws_keep_the_force_balance_and_move_the_normals(study_of):
    study = study_of(
        parts=[
            {
                "name": "duck",
                "sample": "duckbill_planter",
                "options": {"jaw_angle_deg": 4.0},
                "motion": {"kind": "jaws", "angular_velocity_deg_s": 400.0, "max_angle_deg": 30.0},
            }
        ],
        conditions={"drop_height_mm": [250.0], "phase_ms": [5.0]},
        simulation={"after_impact_ms": 6.0, "output_interval_ms": 0.2},
    )
    cond = Condition("duck", 250.0, None, 0.0, (0.0, 0.0), 5.0, 0)
    pc = prepare(study.parts[0], study.pot, study.simulation, cond)
    summary, arrays = run_condition(pc)
    tri, total = arrays["triangle_force"], arrays["wall_mean_force"]
    assert np.count_nonzero(np.abs(tri).sum(axis=(1, 2))) >= 5
    np.testing.assert_allclose(tri.sum(axis=1), total, rtol=0, atol=1e-9 * np.abs(total).max())
    # the jaws keep opening about their hinges at 400 deg/s: each jaw's triangle normals at the last
    # output are its normals at the first turned by 400 deg/s x the time between (closed form)
    from geometry.kinematics import rotation_matrix

    normals = arrays["triangle_normal"]
    turn = np.radians(400.0 * (arrays["time"][-1] - arrays["time"][0]))
    for name, (_point, axis) in pc.part.hinges.items():
        sl = pc.part.blocks[name]
        faces = (pc.part.faces[:, 0] >= sl.start) & (pc.part.faces[:, 0] < sl.stop)
        expected = normals[0][faces] @ rotation_matrix(axis, turn).T
        np.testing.assert_allclose(normals[-1][faces], expected, atol=1e-9)
    # and at the touch the part is at the phase: the jaws 4 + 400 deg/s x 5 ms = 6 degrees open
    hinge_point, hinge_axis = pc.part.hinges["jaw_pos_y"]
    sl = pc.part.blocks["jaw_pos_y"]
    at_touch = pc.part.at(5e-3)[0][sl]
    rest = pc.part.vertices[sl]
    np.testing.assert_allclose(
        at_touch,
        (rest - hinge_point) @ rotation_matrix(hinge_axis, np.radians(2.0)).T + hinge_point,
        atol=1e-12,
    )


def test_thrown_pot_touches_with_the_given_velocity(study_of):
    v = (0.8, 0.0, -2.0)
    study = study_of(
        conditions={"impact_velocity_m_s": [list(v)]},
        simulation={"after_impact_ms": 3.0, "output_interval_ms": 0.1},
    )
    cond = Condition("plate", None, v, 0.0, (0.0, 0.0), 0.0, 0)
    pc = prepare(study.parts[0], study.pot, study.simulation, cond)
    # free flight over the start gap: v_touch = v_start + g t_touch (exact under gravity alone)
    v_touch = pc.velocity[0] + np.array([0.0, 0.0, -9.81]) * pc.touch_time
    np.testing.assert_allclose(v_touch, v, atol=1e-12)
    # the 0.5 mm gap to a level plate closes at the vertical speed 2 m/s (gravity: 1e-3 of it)
    assert pc.touch_time == pytest.approx(0.5e-3 / 2.0, rel=2e-3)
    summary, arrays = run_condition(pc)
    first = int(np.flatnonzero(arrays["wall_peak_force"] > 0)[0])
    # the mass centre still moves with the throw velocity in the interval the contact begins
    np.testing.assert_allclose(arrays["com_velocity"][first - 1], v, atol=5e-3)
    assert summary["impact_speed_m_s"] == pytest.approx(np.linalg.norm(v))
