"""Bad scene specs through `workbench run`: one clear message naming the field path, exit status 2, no file.

These cases are refused while the spec is read, before the engine is built, so they need no engine."""

from __future__ import annotations

import copy

import pytest
from click.testing import CliRunner
from scene_helpers import TWO_SPHERES, leftovers, spec_data, write_spec

from workbench.cli.run import run
from workbench.scene import SpecError, load_spec, parse_spec


def _mutate(fn):
    data = copy.deepcopy(TWO_SPHERES)
    fn(data)
    return data


CASES = [
    (
        "unknown field",
        lambda d: d["spheres"][1].update(radus=0.001),
        ["spheres[1].radus: unknown field", "allowed here: material, radius"],
    ),
    ("unknown top-level section", lambda d: d.update(particles=[]), ["particles: unknown field"]),
    (
        "negative radius",
        lambda d: d["spheres"][1].update(radius=-0.001),
        ["spheres[1].radius: must be > 0 m, got -0.001"],
    ),
    (
        "restitution 0",
        lambda d: d["interactions"][0].update(restitution=0.0),
        ["interactions[0].restitution: must be in (0, 1], got 0"],
    ),
    (
        "restitution above 1",
        lambda d: d["interactions"][1].update(restitution=1.2),
        ["interactions[1].restitution: must be in (0, 1], got 1.2"],
    ),
    (
        "bond index out of range",
        lambda d: d.update(
            bonds=[
                {
                    "spheres": [0, 2],
                    "normal_stiffness": 1e6,
                    "shear_stiffness": 1e6,
                    "normal_strength": 1e4,
                    "shear_strength": 1e4,
                    "radius": 1e-3,
                }
            ]
        ),
        ["bonds[0].spheres[1]: sphere index 2 out of range, allowed 0..1"],
    ),
    (
        "wall with unknown material",
        lambda d: d["walls"][0].update(material="stainless"),
        ["walls[0].material: unknown material 'stainless'", "defined: 'rubber', 'steel'"],
    ),
    (
        "sphere with unknown material",
        lambda d: d["spheres"][0].update(material="clay"),
        ["spheres[0].material: unknown material 'clay'"],
    ),
    (
        "missing interaction",
        lambda d: d["interactions"].pop(0),
        ["interactions: missing for materials 'rubber' and 'steel'", "walls[0] ('plate')"],
    ),
    (
        "poisson ratio 0.5",
        lambda d: d["materials"]["rubber"].update(poisson_ratio=0.5),
        ["materials.rubber.poisson_ratio: must be in [0, 0.5)"],
    ),
    (
        "a number given as text",
        lambda d: d["simulation"].update(duration="20 ms"),
        ["simulation.duration: must be a number, got '20 ms'"],
    ),
    (
        "vector of two numbers",
        lambda d: d["spheres"][0].update(position=[0.0, 0.0]),
        ["spheres[0].position: must be a list of 3 numbers"],
    ),
    (
        "no particles",
        lambda d: d.update(spheres=[]),
        ["spheres: the scene has no particles"],
    ),
    (
        "unknown wall kind",
        lambda d: d["walls"][0].update(kind="cylinder"),
        ["walls[0].kind: must be one of 'plane', 'mesh', got 'cylinder'"],
    ),
    (
        "zero normal",
        lambda d: d["walls"][0].update(normal=[0, 0, 0]),
        ["walls[0].normal: must not be the zero"],
    ),
    (
        "missing mesh file",
        lambda d: d["walls"].append(
            {"kind": "mesh", "name": "jaw", "material": "steel", "file": "no_such_part.stl", "units": "mm"}
        ),
        ["walls[1].file: file not found", "no_such_part.stl"],
    ),
    (
        "mesh file without units",
        lambda d: d["walls"].append(
            {"kind": "mesh", "name": "jaw", "material": "steel", "file": "scene.json"}
        ),
        ["walls[1].units: required with file"],
    ),
    (
        "face index out of range",
        lambda d: d["walls"].append(
            {
                "kind": "mesh",
                "name": "tri",
                "material": "steel",
                "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                "faces": [[0, 1, 3]],
            }
        ),
        ["walls[1].faces[0]: vertex index 3 out of range, allowed 0..2"],
    ),
    (
        "wall name that cannot name an HDF5 group",
        lambda d: d["walls"][0].update(name="plate/top"),
        ["walls[0].name: must be letters, digits, '_', '.' or '-'", "got 'plate/top'"],
    ),
    (
        "duplicate wall names",
        lambda d: d["walls"].append(copy.deepcopy(d["walls"][0])),
        ["walls[1].name: 'plate' is already used by walls[0]"],
    ),
    (
        "output interval above duration",
        lambda d: d["simulation"].update(output_interval=1.0),
        ["simulation.output_interval: must be <= duration"],
    ),
    (
        "body shape missing a dimension",
        lambda d: d.update(
            bodies=[
                {
                    "name": "pot",
                    "material": "rubber",
                    "shape": "frustum",
                    "top_edge": 0.05,
                    "height": 0.05,
                    "particle_radius": 0.002,
                }
            ]
        ),
        ["bodies[0].bottom_edge: required for shape 'frustum'"],
    ),
    (
        "body contact radius below particle radius",
        lambda d: d.update(
            bodies=[
                {
                    "name": "block",
                    "material": "rubber",
                    "shape": "box",
                    "size": [0.01, 0.01, 0.01],
                    "particle_radius": 0.002,
                    "contact_radius": 0.001,
                }
            ]
        ),
        ["bodies[0].contact_radius: must be >= particle_radius"],
    ),
    (
        "card and inline values together",
        lambda d: d["materials"]["steel"].update(card="q235-steel@1.0.0"),
        ["materials.steel: give either card or inline values, not both"],
    ),
]


@pytest.mark.parametrize("name,mutate,expected", CASES, ids=[c[0] for c in CASES])
def test_bad_spec_is_refused_with_its_field_path(tmp_path, name, mutate, expected):
    spec = write_spec(tmp_path, _mutate(mutate))
    out = tmp_path / "result.h5"
    result = CliRunner().invoke(run, [str(spec), "--out", str(out)])
    assert result.exit_code == 2, result.output
    for text in expected:
        assert text in result.output, (text, result.output)
    assert not out.exists()
    assert leftovers(tmp_path) == []


def test_every_problem_is_listed_once(tmp_path):
    data = _mutate(lambda d: (d["spheres"][0].update(radius=-1.0), d["spheres"][1].update(radius=0.0)))
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert info.value.problems == [
        "spheres[0].radius: must be > 0 m, got -1",
        "spheres[1].radius: must be > 0 m, got 0",
    ]


@pytest.mark.parametrize(
    "content,suffix,expected",
    [
        ("[simulation\nduration = 1", ".toml", "malformed TOML"),
        ('{"simulation": {', ".json", "malformed JSON"),
        ("\xff\xfe garbage", ".toml", "not UTF-8"),
        ("", ".yaml", "must end in .toml or .json"),
    ],
)
def test_unreadable_or_malformed_spec_file(tmp_path, content, suffix, expected):
    spec = tmp_path / f"scene{suffix}"
    spec.write_bytes(content.encode("latin-1"))
    out = tmp_path / "result.h5"
    result = CliRunner().invoke(run, [str(spec), "--out", str(out)])
    assert result.exit_code == 2
    assert expected in result.output and str(spec) in result.output
    assert leftovers(tmp_path) == []


def test_missing_spec_file(tmp_path):
    result = CliRunner().invoke(run, [str(tmp_path / "nope.toml"), "--out", str(tmp_path / "r.h5")])
    assert result.exit_code == 2 and "cannot read the file" in result.output


def test_bad_output_paths(tmp_path):
    base_spec = spec_data()
    spec = write_spec(tmp_path, base_spec)
    missing = CliRunner().invoke(run, [str(spec), "--out", str(tmp_path / "no" / "r.h5")])
    assert missing.exit_code == 2 and "does not exist" in missing.output
    suffix = CliRunner().invoke(run, [str(spec), "--out", str(tmp_path / "r.txt")])
    assert suffix.exit_code == 2 and "must end in .h5" in suffix.output
    device = CliRunner().invoke(run, [str(spec), "--out", str(tmp_path / "r.h5"), "--device", "gpu"])
    assert device.exit_code == 2 and "--device: must be 'cpu', 'cuda' or 'cuda:N'" in device.output
    absent = CliRunner().invoke(run, [str(spec), "--out", str(tmp_path / "r.h5"), "--device", "cuda:99"])
    assert absent.exit_code == 2 and "--device: device 'cuda:99' is not available here" in absent.output
    assert leftovers(tmp_path) == []


def test_json_flag_reports_the_error_on_stdout(tmp_path):
    import json

    spec = write_spec(tmp_path, _mutate(lambda d: d["spheres"][0].update(radius=-0.002)))
    result = CliRunner().invoke(run, [str(spec), "--out", str(tmp_path / "r.h5"), "--json"])
    assert result.exit_code == 2
    report = json.loads(result.stdout.strip())
    assert report["ok"] is False and "spheres[0].radius: must be > 0 m, got -0.002" in report["error"]


def test_toml_spec_with_defaults(tmp_path):
    spec = tmp_path / "scene.toml"
    spec.write_text(
        "[simulation]\nduration = 0.5\n\n[materials.steel]\ndensity = 7850\npoisson_ratio = 0.28\n"
        'shear_modulus = 8.2e10\n\n[[spheres]]\nmaterial = "steel"\nradius = 0.01\nposition = [0, 0, 1]\n'
    )
    s = load_spec(spec)
    assert s.simulation.gravity == (0.0, 0.0, -9.81)
    assert s.simulation.output_interval_s == pytest.approx(0.005)  # duration / 100
    assert s.simulation.time_step is None and s.simulation.device == "cpu"
    assert s.spheres.velocity[0].tolist() == [0.0, 0.0, 0.0] and not s.spheres.kinematic[0]
    # one sphere and no walls: nothing can touch, so no interaction is required
    assert s.touching_pairs() == {}


def test_relative_files_resolve_against_the_spec_folder(tmp_path):
    base_spec = spec_data()
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "jaw.stl").write_text("solid x\nendsolid x\n")
    base_spec["walls"].append(
        {"kind": "mesh", "name": "jaw", "material": "steel", "file": "parts/jaw.stl", "units": "mm"}
    )
    spec = load_spec(write_spec(tmp_path, base_spec))
    assert spec.walls[1].file == str((tmp_path / "parts" / "jaw.stl").resolve())


def test_every_number_field_states_its_unit():
    """Every numeric property of the schema ends its description with a [unit] ([-] or [dimensionless]
    for pure numbers), so a user reading `workbench run --help`-level docs never guesses metres vs mm."""
    from workbench.scene import json_schema

    schema = json_schema()
    checked = 0
    for model_name, model in schema["$defs"].items():
        for field, prop in model.get("properties", {}).items():
            types = {prop.get("type")} | {p.get("type") for p in prop.get("anyOf", [])}
            if prop.get("type") == "array" and prop.get("prefixItems"):
                types |= {p.get("type") for p in prop["prefixItems"]}
            if "number" in types or "integer" in types:
                checked += 1
                desc = prop.get("description", "")
                assert "[" in desc and "]" in desc, f"{model_name}.{field}: {desc!r}"
    assert checked > 40  # the walk really reached the models
    radius = schema["$defs"]["SphereSpec"]["properties"]["radius"]["description"]
    assert radius.endswith("[m]")


def test_example_scenes_are_valid():
    from pathlib import Path

    import workbench

    folder = Path(workbench.__file__).parent / "examples" / "scenes"
    specs = sorted(folder.glob("*.toml"))
    assert {p.name for p in specs} >= {"two_spheres.toml", "pot_drop.toml", "duckbill_jaws.toml"}
    for path in specs:
        spec = load_spec(path)
        assert spec.simulation.duration > 0
    pot = load_spec(folder / "pot_drop.toml")
    assert pot.materials["pot"].card == "sunflower-pot-50@3.1.0" and pot.interactions == []
    assert pot.bodies[0].velocity == (0.0, 0.0, -2.62)
