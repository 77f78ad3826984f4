"""The reported inputs that ended in a traceback or blamed the wrong cause, each refused by
`workbench run SPEC --check` with exit status 2 and a message naming the field; and the limits behind the
runnability checks (`workbench.scene.checks`), from their closed-form values."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from workbench.cli.run import run
from workbench.scene import checks

SCENES = Path(__file__).resolve().parents[2] / "workbench" / "examples" / "scenes"


def _example(name: str) -> dict:
    return tomllib.loads((SCENES / name).read_text())


def _check(tmp_path: Path, data: dict, name: str = "spec.json"):
    """Write `data` as a JSON spec in the examples folder's place (so relative mesh paths resolve) and run
    `workbench run --check` on it in-process; a traceback fails the test."""
    spec = tmp_path / name
    spec.write_text(json.dumps(data, allow_nan=True))
    return CliRunner().invoke(run, [str(spec), "--check"], catch_exceptions=False)


def _duckbill() -> dict:
    data = _example("duckbill_jaws.toml")
    for wall in data["walls"]:
        wall["file"] = str((SCENES / wall["file"]).resolve())
    return data


def _set(path, value):
    def mutate(d):
        *head, last = path
        for key in head:
            d = d[key]
        if value is _DELETE:
            del d[last]
        else:
            d[last] = value

    return mutate


_DELETE = object()
INF, NAN = math.inf, math.nan

# (mutation of duckbill_jaws.toml, the field the message must name)
MOTION_CASES = [
    (("walls", 1, "motion", 0, "kind"), "", "walls[1].motion[0].kind"),
    (("walls", 1, "motion", 1, "velocity"), [0.2, 0.0], "walls[1].motion[1].velocity"),
    (("walls", 1, "motion", 0, "axis"), [INF, 0.0, 0.0], "walls[1].motion[0].axis"),
    (("walls", 0, "motion", 0, "angular_velocity"), "fast", "walls[0].motion[0].angular_velocity"),
    (("walls", 0, "motion", 0, "angular_velocity"), NAN, "walls[0].motion[0].angular_velocity"),
    (("walls", 0, "motion", 0, "point"), [0.0, 0.05], "walls[0].motion[0].point"),
    (("walls", 0, "motion", 1, "velocity"), [0.2, 0.0, -INF], "walls[0].motion[1].velocity"),
    (("walls", 1, "motion", 0, "axis"), [0.0, 0.0, 0.0], "walls[1].motion[0].axis"),
    (("walls", 0, "motion", 1, "speed"), 1.0, "walls[0].motion[1].speed"),
    (("walls", 1, "motion", 1, "velocity"), _DELETE, "walls[1].motion[1].velocity"),
    (("walls", 0, "motion", 0, "kind"), _DELETE, "walls[0].motion[0].kind"),
    (("walls", 1, "motion"), {"kind": "translation", "velocity": [1.0, 2.0]}, "walls[1].motion.velocity"),
]


@pytest.mark.parametrize(("path", "value", "field"), MOTION_CASES, ids=[c[2] for c in MOTION_CASES])
def test_a_wrong_motion_value_is_refused_naming_it(tmp_path, path, value, field):
    data = _duckbill()
    _set(path, value)(data)
    result = _check(tmp_path, data)
    assert result.exit_code == 2, result.output
    assert f"{field}:" in result.output
    assert "Traceback" not in result.output
    # only the branch of the union that the input is (a list of motions, or one motion) is explained
    assert "valid dictionary" not in result.output and "valid list" not in result.output


def test_a_motion_of_no_kind_at_all_names_what_it_may_be(tmp_path):
    data = _duckbill()
    data["walls"][0]["motion"] = 5
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    line = next(x for x in result.output.splitlines() if "walls[0].motion" in x)
    assert "valid list" in line and "valid dictionary" in line and line.rstrip().endswith("got 5")


def test_sphere_far_outside_the_neighbour_grid_is_refused_by_check(tmp_path):
    data = _example("two_spheres.toml")
    data["spheres"][1]["position"][1] = 1e308
    result = _check(tmp_path, data)
    assert result.exit_code == 2, result.output
    assert "spheres[1].position: y = 1e+308 m is outside the domain" in result.output


def _two_spheres_at(tmp_path, y: float):
    data = _example("two_spheres.toml")
    data["spheres"][1]["position"] = [0.0, y, 0.01]
    return _check(tmp_path, data)


def test_domain_limits_follow_the_grid_cell_width(tmp_path):
    # R = 5 mm for both: cell 2 R + 0.6 R = 13 mm; extent limit 2^20 cells = 13631.5 m,
    # coordinate limit 2^30 cells = 1.396e7 m
    width = 2 * 0.005 + 0.6 * 0.005
    extent = 2.0**20 * width
    assert _two_spheres_at(tmp_path, 0.99 * extent).exit_code == 0
    refused = _two_spheres_at(tmp_path, 1.01 * extent)
    assert refused.exit_code == 2
    both = f"spheres[0].position (y = 0 m) and spheres[1].position (y = {1.01 * extent:g} m)"
    assert both in refused.output
    assert "span 1.38e+04 m along y" in refused.output
    assert f"{extent:.3g} m" in refused.output
    both_far = _example("two_spheres.toml")
    for s in both_far["spheres"]:
        s["position"][0] = 1.01 * 2.0**30 * width
    far = _check(tmp_path, both_far)
    assert far.exit_code == 2
    assert "spheres[0].position: x = " in far.output and "spheres[1].position: x = " in far.output


def test_coincident_spheres_in_the_bonded_column_are_refused_naming_both(tmp_path):
    data = _example("bonded_column.toml")
    data["spheres"]["position"][5] = list(data["spheres"]["position"][4])
    result = _check(tmp_path, data)
    assert result.exit_code == 2, result.output
    assert "spheres.position[4] and spheres.position[5]: the spheres have the same centre" in result.output


@pytest.mark.parametrize(("distance_mm", "refused"), [(7.4, True), (7.6, False)])
def test_overlap_threshold_is_the_reduced_radius(tmp_path, distance_mm, refused):
    # equal spheres R = 5 mm: R* = 2.5 mm, so centres closer than 2 R - R* = 7.5 mm are refused
    data = _example("two_spheres.toml")
    data["spheres"][1]["position"] = [distance_mm * 1e-3, 0.0, 0.005]
    result = _check(tmp_path, data)
    if refused:
        assert result.exit_code == 2
        assert "spheres[0].position and spheres[1].position: the spheres overlap by 0.0026 m" in result.output
    else:
        assert result.exit_code == 0, result.output


def test_unequal_spheres_use_their_reduced_radius():
    # r = 1 and 3 mm: R* = 0.75 mm; limit on the centre distance 4 - 0.75 = 3.25 mm
    class _Spheres:
        position = [[0.0, 0.0, 0.0], [3.2e-3, 0.0, 0.0]]
        radius = [1e-3, 3e-3]

        def __len__(self):
            return 2

        def path(self, column, i):
            return f"spheres[{i}].{column}"

    class _Scene:
        spec = type("S", (), {"spheres": _Spheres(), "bodies": []})()
        bodies: list = []

    particles = checks._Particles(_Scene())
    assert len(checks.overlap_problems(particles)) == 1
    particles.position[1, 0] = 3.3e-3
    assert checks.overlap_problems(particles) == []


def test_huge_duration_is_refused_naming_it(tmp_path):
    data = _example("two_spheres.toml")
    data["simulation"]["duration"] = 1e300
    data["simulation"].pop("output_interval")
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    assert "simulation.duration: 1e+300 s takes" in result.output


def test_check_still_accepts_every_example(tmp_path):
    for name in ("two_spheres.toml", "bonded_column.toml"):
        data = copy.deepcopy(_example(name))
        assert _check(tmp_path, data).exit_code == 0


def test_vectors_too_long_to_square_are_refused_naming_them(tmp_path):
    data = _example("two_spheres.toml")
    data["spheres"][1]["velocity"] = [0.0, 0.0, -1e200]  # finite, but |v|^2 overflows
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    assert "spheres[1].velocity: too large: its squared length overflows" in result.output
    data = _example("two_spheres.toml")
    data["walls"][0]["normal"] = [1e308, 0.0, 1.0]
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    assert "walls[0].normal: components too large to normalise" in result.output


def test_mass_that_overflows_names_radius_and_density(tmp_path):
    data = _example("two_spheres.toml")
    data["materials"]["rubber"]["density"] = 1e308
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    assert "spheres[0].radius and materials.rubber.density: the mass" in result.output


def test_an_optional_file_given_as_null_is_absent(tmp_path):
    data = _duckbill()
    data["walls"][0]["file"] = None
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    assert "walls[0]: a mesh wall needs file and units, or both vertices and faces" in result.output


def test_mesh_wall_speed_too_large_to_square_is_refused(tmp_path):
    data = _duckbill()
    data["walls"][0]["motion"][1]["velocity"] = [1e308, 0.0, 0.0]
    result = _check(tmp_path, data)
    assert result.exit_code == 2
    assert "walls[0].motion[1].velocity: too large: its squared length overflows" in result.output


@pytest.mark.parametrize(("z_mm", "refused"), [(-1.0, True), (0.5, False), (-6.0, False)])
def test_sphere_starting_behind_a_plane_wall(tmp_path, z_mm, refused):
    # R = 5 mm, plate through the origin facing +z: a centre at -1 mm overlaps 6 mm > R (refused); at
    # +0.5 mm 4.5 mm < R; at -6 mm the sphere is wholly behind the plate, which the engine ignores
    data = _example("two_spheres.toml")
    data["spheres"][0]["position"] = [0.0, 0.0, z_mm * 1e-3]
    result = _check(tmp_path, data)
    assert result.exit_code == (2 if refused else 0), result.output
    if refused:
        expected = "spheres[0].position: the sphere's centre is 0.001 m behind walls[0] ('plate')"
        assert expected in result.output
