"""Loose spheres and bonds given as arrays (workbench.scene.arrays): columns inline in JSON or TOML, or in an
.npz / .h5 file. The forms read into the same arrays and give bit-identical runs; every bad array is refused
with its name and the index at fault."""

from __future__ import annotations

import copy
import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from scene_helpers import leftovers, write_spec

from workbench.cli.run import run
from workbench.scene import SpecError, build_scene, load_spec, parse_spec
from workbench.scene.arrays import MAX_LISTED

BOND = {
    "normal_stiffness": 1e9,
    "shear_stiffness": 1e9,
    "normal_strength": 1e6,
    "shear_strength": 1e6,
    "radius": 0.002,
}


def _lattice():
    """A 2 x 2 x 3 column of touching 5 mm spheres of two materials (the lower six rubber, the upper six
    clay, so the builder adds two runs), bonded to their face neighbours, falling at 0.3 m/s onto a plate
    from 0.5 mm above it; one sphere spins, one carries a force."""
    r = 0.005
    idx = [(i, j, k) for k in range(3) for j in range(2) for i in range(2)]
    position = [[2 * r * i, 2 * r * j, 2 * r * k + r + 5e-4] for i, j, k in idx]
    material = ["rubber"] * 6 + ["clay"] * 6
    pairs = [
        [a, b]
        for a in range(len(idx))
        for b in range(a + 1, len(idx))
        if sum(abs(x - y) for x, y in zip(idx[a], idx[b], strict=True)) == 1
    ]
    velocity = [[0.0, 0.0, -0.3]] * len(idx)
    angular = [[0.0, 0.0, 0.0]] * len(idx)
    angular[7] = [0.0, 5.0, 0.0]
    force = [[0.0, 0.0, 0.0]] * len(idx)
    force[11] = [1e-3, 0.0, 0.0]
    radius = [r] * len(idx)
    radius[3] = 0.0049
    return dict(
        position=position,
        material=material,
        radius=radius,
        velocity=velocity,
        angular_velocity=angular,
        force=force,
        pairs=pairs,
    )


def _base() -> dict:
    inter = {"restitution": 0.5, "static_friction": 0.5, "rolling_friction": 0.1}
    return {
        "simulation": {"duration": 0.004, "output_interval": 0.001},
        "materials": {
            "rubber": {"density": 1000.0, "poisson_ratio": 0.3, "shear_modulus": 1.0e6},
            "clay": {"density": 1500.0, "poisson_ratio": 0.3, "shear_modulus": 2.0e6},
            "steel": {"density": 7850.0, "poisson_ratio": 0.28, "shear_modulus": 8.2e10},
        },
        "interactions": [
            {"materials": [a, b], **inter}
            for a, b in (("rubber", "rubber"), ("rubber", "clay"), ("clay", "clay"), ("rubber", "steel"))
        ]
        + [{"materials": ["clay", "steel"], **inter}],
        "walls": [{"kind": "plane", "name": "plate", "material": "steel"}],
    }


def per_object() -> dict:
    lat = _lattice()
    data = _base()
    data["spheres"] = [
        {
            "material": m,
            "radius": r,
            "position": p,
            "velocity": v,
            "angular_velocity": w,
            "force": f,
        }
        for m, r, p, v, w, f in zip(
            lat["material"],
            lat["radius"],
            lat["position"],
            lat["velocity"],
            lat["angular_velocity"],
            lat["force"],
            strict=True,
        )
    ]
    data["bonds"] = [{"spheres": p, **BOND} for p in lat["pairs"]]
    return data


def columns() -> dict:
    lat = _lattice()
    data = _base()
    data["spheres"] = {
        "material": lat["material"],
        "radius": lat["radius"],
        "position": lat["position"],
        "velocity": [0.0, 0.0, -0.3],  # one value for all
        "angular_velocity": lat["angular_velocity"],
        "force": lat["force"],
    }
    data["bonds"] = {"pairs": lat["pairs"], **BOND}
    return data


def _arrays() -> dict[str, np.ndarray]:
    lat = _lattice()
    return {
        "spheres/material": np.array(lat["material"]),
        "spheres/radius": np.array(lat["radius"]),
        "spheres/position": np.array(lat["position"]),
        "spheres/angular_velocity": np.array(lat["angular_velocity"]),
        "spheres/force": np.array(lat["force"]),
        "bonds/pairs": np.array(lat["pairs"]),
        **{f"bonds/{k}": np.full(len(lat["pairs"]), v) for k, v in BOND.items()},
    }


def from_npz(folder) -> dict:
    np.savez(folder / "pot.npz", **_arrays())
    data = _base()
    data["spheres"] = {"file": "pot.npz", "velocity": [0.0, 0.0, -0.3]}
    data["bonds"] = {"file": "pot.npz"}
    return data


def from_h5(folder) -> dict:
    with h5py.File(folder / "pot.h5", "w") as f:
        for key, value in _arrays().items():
            if value.dtype.kind == "U":
                f.create_dataset(key, data=value.astype(object), dtype=h5py.string_dtype())
            else:
                f.create_dataset(key, data=value)
    data = _base()
    data["spheres"] = {"file": "pot.h5", "velocity": [0.0, 0.0, -0.3]}
    data["bonds"] = {"file": "pot.h5"}
    return data


def _toml(folder) -> str:
    """The columnar scene as TOML (arrays inline)."""
    lat = _lattice()

    def arr(v):
        return json.dumps(v)

    head = (
        "[simulation]\nduration = 0.004\noutput_interval = 0.001\n\n"
        "[materials.rubber]\ndensity = 1000.0\npoisson_ratio = 0.3\nshear_modulus = 1.0e6\n\n"
        "[materials.clay]\ndensity = 1500.0\npoisson_ratio = 0.3\nshear_modulus = 2.0e6\n\n"
        "[materials.steel]\ndensity = 7850.0\npoisson_ratio = 0.28\nshear_modulus = 8.2e10\n\n"
    )
    inter = "".join(
        f'[[interactions]]\nmaterials = ["{a}", "{b}"]\nrestitution = 0.5\nstatic_friction = 0.5\n'
        "rolling_friction = 0.1\n\n"
        for a, b in (
            ("rubber", "rubber"),
            ("rubber", "clay"),
            ("clay", "clay"),
            ("rubber", "steel"),
            ("clay", "steel"),
        )
    )
    spheres = (
        f"[spheres]\nmaterial = {arr(lat['material'])}\nradius = {arr(lat['radius'])}\n"
        f"position = {arr(lat['position'])}\nvelocity = [0.0, 0.0, -0.3]\n"
        f"angular_velocity = {arr(lat['angular_velocity'])}\nforce = {arr(lat['force'])}\n\n"
    )
    bonds = f"[bonds]\npairs = {arr(lat['pairs'])}\n" + "".join(f"{k} = {v!r}\n" for k, v in BOND.items())
    walls = '\n[[walls]]\nkind = "plane"\nname = "plate"\nmaterial = "steel"\n'
    path = folder / "scene.toml"
    path.write_text(head + inter + spheres + bonds + walls)
    return path


FORMS = ["per_object", "columns", "npz", "h5", "toml"]


def _spec_file(folder, form):
    if form == "toml":
        return _toml(folder)
    data = {"per_object": per_object, "columns": columns}.get(form)
    data = data() if data else {"npz": from_npz, "h5": from_h5}[form](folder)
    return write_spec(folder, data, f"{form}.json")


# ------------------------------------------------------------------------------------ same arrays, same run


@pytest.mark.parametrize("form", FORMS[1:])
def test_every_form_reads_into_the_same_arrays(tmp_path, form):
    ref = load_spec(_spec_file(tmp_path, "per_object"))
    spec = load_spec(_spec_file(tmp_path, form))
    assert spec.spheres.form == "columns" and ref.spheres.form == "objects"
    assert spec.spheres.material_names == ref.spheres.material_names == ("rubber", "clay")
    for name in (
        "material_index",
        "radius",
        "position",
        "velocity",
        "angular_velocity",
        "kinematic",
        "force",
    ):
        a, b = getattr(spec.spheres, name), getattr(ref.spheres, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert a.tobytes() == b.tobytes(), name  # bit for bit
    for name in (
        "pairs",
        "normal_stiffness",
        "shear_stiffness",
        "normal_strength",
        "shear_strength",
        "radius",
    ):
        assert getattr(spec.bonds, name).tobytes() == getattr(ref.bonds, name).tobytes(), name
    assert len(spec.spheres) == 12 and len(spec.bonds) == 20


def test_the_forms_give_bit_identical_runs(tmp_path):
    """The engine's frames of every form equal those of the per-object form exactly."""
    from workbench.engine import Simulation

    runs = {}
    for form in FORMS:
        spec = load_spec(_spec_file(tmp_path, form))
        model, _ = build_scene(spec)
        runs[form] = Simulation(model).run(spec.simulation.duration, spec.simulation.output_interval_s)
    ref = runs["per_object"]
    assert len(ref) == 6  # t = 0 and every 1 ms to 4 ms
    # the run does something: the column reaches the plate and bounces, the spinning sphere keeps spinning
    assert ref[-1].wall_peak_force[0] > 0 and abs(ref[-1].particle_angular_velocity[7, 1]) > 0
    for form, frames in runs.items():
        assert len(frames) == len(ref), form
        for a, b in zip(frames, ref, strict=True):
            for name in (
                "particle_position",
                "particle_velocity",
                "particle_angular_velocity",
                "wall_force",
                "wall_impulse",
                "wall_peak_force",
                "bond_intact",
            ):
                assert np.asarray(getattr(a, name)).tobytes() == np.asarray(getattr(b, name)).tobytes(), (
                    form,
                    name,
                )


def test_cli_results_are_identical_and_record_the_columns(tmp_path):
    outs = {}
    for form in ("per_object", "npz"):
        out = tmp_path / f"{form}.h5"
        result = CliRunner().invoke(run, [str(_spec_file(tmp_path, form)), "--out", str(out), "--json"])
        assert result.exit_code == 0, result.output
        summary = json.loads(result.stdout)
        assert summary["particle_count"] == 12 and summary["bond_count"] == 20
        assert 0 < summary["startup_s"] and 0 < summary["startup_cpu_s"]
        outs[form] = out
    with h5py.File(outs["per_object"], "r") as a, h5py.File(outs["npz"], "r") as b:
        names = []
        a.visit(lambda n: names.append(n) if isinstance(a[n], h5py.Dataset) else None)
        assert "particles/position" in names and "bonds/intact" in names
        for name in names:
            assert np.array_equal(a[name][()], b[name][()]), name
        rec_a, rec_b = json.loads(a.attrs["spec"]), json.loads(b.attrs["spec"])
    # per-object entries are recorded as columns (one value where all share it) ...
    assert rec_a["spheres"]["velocity"] == [0.0, 0.0, -0.3]
    assert rec_a["spheres"]["material"][:7] == ["rubber"] * 6 + ["clay"]
    assert rec_a["bonds"]["normal_stiffness"] == 1e9 and len(rec_a["bonds"]["pairs"]) == 20
    # ... and a file by its path and digest, with the columns given inline
    assert rec_b["spheres"]["file"] == str((tmp_path / "pot.npz").resolve())
    assert len(rec_b["spheres"]["sha256"]) == 64 and rec_b["spheres"]["velocity"] == [0.0, 0.0, -0.3]
    assert "position" not in rec_b["spheres"]
    # a record is a valid spec again, and reads into the same arrays
    for rec in (rec_a, rec_b):
        rec.pop("resolved")
        again = parse_spec(rec)
        assert (
            again.spheres.position.tobytes()
            == load_spec(_spec_file(tmp_path, "per_object")).spheres.position.tobytes()
        )


def test_columns_take_numpy_arrays_and_keep_them_writeable():
    data = columns()
    position = np.array(data["spheres"]["position"])
    data["spheres"]["position"] = position
    spec = parse_spec(data)
    assert position.flags.writeable and not spec.spheres.position.flags.writeable
    position[0, 0] = 1.0  # the spec kept its own copy
    assert spec.spheres.position[0, 0] == 0.0


def test_defaults_and_one_value_for_all():
    data = columns()
    data["spheres"] = {"material": "rubber", "radius": 0.005, "position": data["spheres"]["position"]}
    spec = parse_spec(data)
    s = spec.spheres
    assert s.material_names == ("rubber",) and np.all(s.material_index == 0)
    assert np.all(s.radius == 0.005) and s.radius.shape == (12,)
    assert np.all(s.velocity == 0.0) and s.velocity.shape == (12, 3) and not s.kinematic.any()


def test_empty_columns_and_bodies_only():
    data = _base()
    data["spheres"] = {"material": "rubber", "radius": 0.005, "position": []}
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert info.value.problems == [
        "spheres: the scene has no particles; add at least one [[spheres]] or [[bodies]] entry"
    ]


def test_material_runs_become_builder_runs():
    """Global particle id k is sphere k whatever the runs of materials; masses follow the materials."""
    spec = parse_spec(columns())
    model, prov = build_scene(spec)
    np.testing.assert_array_equal(model.initial_position, spec.spheres.position)
    assert prov.particle_groups["spheres"] == [0, 12]
    volume = 4.0 / 3.0 * np.pi * spec.spheres.radius**3
    expected = np.where(np.arange(12) < 6, 1000.0, 1500.0) * volume
    np.testing.assert_allclose(model.particle_mass, expected, rtol=1e-15)
    np.testing.assert_array_equal(model.bond_pairs, spec.bonds.pairs)


# ------------------------------------------------------------------------------------------- bad arrays


def _set(block, key, value):
    def edit(data):
        data[block][key] = value

    return edit


def _set_item(block, key, index, value):
    def edit(data):
        data[block][key][index] = value

    return edit


def _drop(block, key):
    def edit(data):
        del data[block][key]

    return edit


BAD_COLUMNS = [
    (
        "negative radius",
        _set_item("spheres", "radius", 3, -1e-3),
        ["spheres.radius[3]: must be > 0 m, got -0.001"],
    ),
    ("radius 0 for all", _set("spheres", "radius", 0.0), ["spheres.radius: must be > 0 m, got 0"]),
    (
        "non-finite position",
        _set_item("spheres", "position", 2, [0.0, float("nan"), 0.0]),
        ["spheres.position[2]: must be finite, got [0, nan, 0]"],
    ),
    (
        "position of two numbers",
        lambda d: d["spheres"].update(position=[p[:2] for p in d["spheres"]["position"]]),
        ["spheres.position: must be an array of shape (12, 3), one entry per sphere, got shape (12, 2)"],
    ),
    (
        "ragged position",
        _set_item("spheres", "position", 4, [0.0, 0.0]),
        ["spheres.position: must be numbers (a nested list of one shape)"],
    ),
    (
        "one entry written as a table",
        _set("spheres", "position", [0.0, 0.0, 0.01]),
        [
            "spheres.position: must be an array of shape (n, 3), one entry per sphere, got shape (3,)",
            "[[spheres]]",
        ],
    ),
    (
        "radius list one short",
        lambda d: d["spheres"]["radius"].pop(),
        [
            "spheres.radius: must be a number for all spheres, or an array of shape (12,), one per sphere, "
            "got shape (11,)"
        ],
    ),
    (
        "velocity of the wrong shape",
        _set("spheres", "velocity", [[0.0, 0.0, 1.0]] * 11),
        [
            "spheres.velocity: must be a list of 3 numbers for all spheres, or an array of shape (12, 3)",
            "(11, 3)",
        ],
    ),
    ("radius as text", _set_item("spheres", "radius", 1, "5 mm"), ["spheres.radius: must be numbers, got"]),
    (
        "radius true",
        _set_item("spheres", "radius", 1, True),
        ["spheres.radius: must be numbers (not true/false)"],
    ),
    (
        "kinematic as a number",
        _set("spheres", "kinematic", 1),
        ["spheres.kinematic: must be true or false, got 1"],
    ),
    (
        "unknown material of one sphere",
        _set_item("spheres", "material", 8, "mud"),
        ["spheres.material[8]: unknown material 'mud'; defined: 'rubber', 'clay', 'steel'"],
    ),
    (
        "unknown material of all",
        _set("spheres", "material", "mud"),
        ["spheres.material: unknown material 'mud'; defined:"],
    ),
    (
        "material as a number",
        _set("spheres", "material", 3),
        ["spheres.material: must be material names (text), got 3"],
    ),
    (
        "unknown column",
        lambda d: d["spheres"].update(radii=d["spheres"].pop("radius")),
        ["spheres.radii: unknown field; allowed here: file, sha256, material, radius, position"],
    ),
    ("missing position", _drop("spheres", "position"), ["spheres.position: required field is missing"]),
    ("missing bond radius", _drop("bonds", "radius"), ["bonds.radius: required field is missing"]),
    (
        "bond end out of range",
        _set_item("bonds", "pairs", 5, [3, 12]),
        ["bonds.pairs[5][1]: sphere index 12 out of range, allowed 0..11"],
    ),
    (
        "negative bond end",
        _set_item("bonds", "pairs", 0, [-1, 1]),
        ["bonds.pairs[0][0]: sphere index -1 out of range, allowed 0..11"],
    ),
    (
        "self-bond",
        _set_item("bonds", "pairs", 2, [4, 4]),
        ["bonds.pairs[2]: must name two different spheres, got [4, 4]"],
    ),
    (
        "repeated bond, reversed",
        lambda d: d["bonds"]["pairs"].append(d["bonds"]["pairs"][3][::-1]),
        ["bonds.pairs[20]: repeats the bond bonds.pairs[3] (spheres 1 and 3)"],
    ),
    ("bond indices as floats", _set_item("bonds", "pairs", 0, [0.0, 1.0]), ["bonds.pairs: must be integers"]),
    (
        "negative stiffness of one bond",
        _set("bonds", "normal_stiffness", [1e9] * 7 + [-1.0] + [1e9] * 12),
        ["bonds.normal_stiffness[7]: must be > 0 N/m^3, got -1"],
    ),
    (
        "zero strength for all",
        _set("bonds", "shear_strength", 0),
        ["bonds.shear_strength: must be > 0 Pa, got 0"],
    ),
    ("spheres as a number", lambda d: d.update(spheres=3), ["spheres: must be a list of sphere entries"]),
    ("bonds as text", lambda d: d.update(bonds="pairs.npz"), ["bonds: must be a list of bond entries"]),
    ("sha256 without a file", _set("spheres", "sha256", "ab"), ["spheres.sha256: only with file"]),
]


@pytest.mark.parametrize("name,edit,expected", BAD_COLUMNS, ids=[c[0] for c in BAD_COLUMNS])
def test_bad_columns_name_the_array_and_index(name, edit, expected):
    data = copy.deepcopy(columns())
    edit(data)
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    text = "\n".join(info.value.problems)
    for part in expected:
        assert part in text, (part, text)


def test_many_bad_values_are_listed_up_to_a_limit():
    data = columns()
    data["spheres"]["radius"] = [-1e-3] * 12
    data["bonds"]["pairs"] = [[0, 99]] * 3 + data["bonds"]["pairs"][3:]
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    lines = info.value.problems
    assert lines[:MAX_LISTED] == [
        f"spheres.radius[{i}]: must be > 0 m, got -0.001" for i in range(MAX_LISTED)
    ]
    assert lines[MAX_LISTED] == f"spheres.radius: {12 - MAX_LISTED} more entries like the ones above"
    # the bonds' own problems (repeats) are listed with the spheres' (range checks need valid spheres)
    assert "bonds.pairs[1]: repeats the bond bonds.pairs[0] (spheres 0 and 99)" in lines


def test_problems_in_both_blocks_and_elsewhere_are_listed_together():
    data = columns()
    data["spheres"]["radius"] = 0.0
    data["bonds"]["radius"] = -1.0
    data["simulation"]["duration"] = -1.0
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert info.value.problems == [
        "simulation.duration: must be > 0 s, got -1",
        "spheres.radius: must be > 0 m, got 0",
        "bonds.radius: must be > 0 m, got -1",
    ]


# ------------------------------------------------------------------------------------ per-object entries


def test_per_object_problems_keep_their_paths():
    """A bad value among many entries: numpy finds it, pydantic words it exactly as before."""
    data = per_object()
    data["spheres"] = [copy.deepcopy(s) for s in data["spheres"] * 40]  # 480 spheres
    for k, s in enumerate(data["spheres"]):
        s["position"] = [0.011 * (k % 20), 0.011 * (k // 20), 0.01]
    data["spheres"][250]["radius"] = -1
    data["spheres"][251]["radus"] = 0.001
    data["bonds"][4]["spheres"] = [2, 2]
    data["bonds"].append(dict(data["bonds"][0]))
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert info.value.problems == [
        "spheres[250].radius: must be > 0 m, got -1",
        "spheres[251].radus: unknown field; allowed here: material, radius, position, velocity, "
        "angular_velocity, kinematic, force",
        "bonds[4].spheres: must name two different spheres, got [2, 2]",
    ]
    data["spheres"][250]["radius"] = 0.005
    del data["spheres"][251]["radus"]
    data["bonds"][4]["spheres"] = _lattice()["pairs"][4]
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert info.value.problems == ["bonds[20].spheres: repeats the bond bonds[0].spheres (spheres 0 and 1)"]


def test_per_object_values_pydantic_accepts_still_pass():
    """Values only the per-object models take (a bool kinematic given as 1, bond ends as 1.0) still load."""
    data = per_object()
    data["spheres"][0]["kinematic"] = 1
    data["bonds"][0]["spheres"] = [0.0, 1.0]
    spec = parse_spec(data)
    assert spec.spheres.kinematic[0] and not spec.spheres.kinematic[1:].any()
    assert spec.bonds.pairs[0].tolist() == [0, 1] and spec.bonds.pairs.dtype == np.int64


def test_bulk_density_note_names_the_spheres():
    from workbench.scene import resolve_scene

    data = columns()
    data["materials"]["clay"]["density_kind"] = "bulk"
    scene = resolve_scene(parse_spec(data))
    assert scene.notes == [
        "spheres: material 'clay' has a bulk density, used as the density of its 6 sphere(s)"
    ]


# ---------------------------------------------------------------------------------------------- files


def test_file_problems(tmp_path):
    base = from_npz(tmp_path)

    def refused(edit, *expected):
        data = copy.deepcopy(base)
        edit(data)
        with pytest.raises(SpecError) as info:
            load_spec(write_spec(tmp_path, data))
        text = "\n".join(info.value.problems)
        for part in expected:
            assert part in text, (part, text)

    refused(_set("spheres", "file", "missing.npz"), "spheres.file: file not found", "missing.npz")
    (tmp_path / "pot.csv").write_text("x,y,z\n")
    refused(
        _set("spheres", "file", "pot.csv"), "spheres.file: must be an .npz, .h5 or .hdf5 file, got 'pot.csv'"
    )
    (tmp_path / "broken.npz").write_bytes(b"not a zip file")
    refused(_set("spheres", "file", "broken.npz"), "spheres.file: cannot read", "broken.npz")
    (tmp_path / "broken.h5").write_bytes(b"not hdf5")
    refused(_set("bonds", "file", "broken.h5"), "bonds.file: cannot read", "broken.h5")
    refused(
        _set("spheres", "radius", 0.005), "spheres.radius: given both inline and in pot.npz; give it once"
    )
    refused(_set("spheres", "sha256", "0" * 64), "spheres.sha256: the file", "expected '000")
    np.savez(tmp_path / "typo.npz", radii=np.ones(3), position=np.zeros((3, 3)), material="rubber")
    refused(_set("spheres", "file", "typo.npz"), "spheres.file: unknown array 'radii' in typo.npz; allowed:")
    np.savez(tmp_path / "short.npz", position=np.zeros((3, 3)), material="rubber")
    refused(
        _set("spheres", "file", "short.npz"),
        "spheres.radius: required field is missing (inline or in the file)",
    )
    np.savez(
        tmp_path / "nan.npz", position=np.zeros((3, 3)), radius=[0.005, np.inf, 0.005], material="rubber"
    )
    refused(_set("spheres", "file", "nan.npz"), "spheres.radius[1]: must be finite, got inf")
    np.savez(
        tmp_path / "objects.npz",
        position=np.zeros((3, 3)),
        radius=np.array([True, False, True]),
        material="x",
    )
    refused(_set("spheres", "file", "objects.npz"), "spheres.radius: must be numbers, got an array of bool")


def test_a_matching_digest_and_top_level_arrays(tmp_path):
    import hashlib

    lat = _lattice()
    np.savez(tmp_path / "s.npz", position=np.array(lat["position"]), radius=np.array(lat["radius"]))
    digest = hashlib.sha256((tmp_path / "s.npz").read_bytes()).hexdigest()
    data = per_object()
    data["spheres"] = {"file": "s.npz", "sha256": digest.upper(), "material": lat["material"]}
    spec = load_spec(write_spec(tmp_path, data))
    assert spec.spheres.source == {"file": str((tmp_path / "s.npz").resolve()), "sha256": digest}
    assert spec.spheres.material_names == ("rubber", "clay")


# ----------------------------------------------------------------------------------------------- the CLI


def test_cli_refuses_bad_columns_with_status_2(tmp_path):
    data = columns()
    data["spheres"]["radius"][5] = -0.001
    out = tmp_path / "r.h5"
    result = CliRunner().invoke(run, [str(write_spec(tmp_path, data)), "--out", str(out)])
    assert result.exit_code == 2
    assert "spheres.radius[5]: must be > 0 m, got -0.001" in result.output
    assert leftovers(tmp_path) == []


def test_profile_start_lists_the_phases(tmp_path):
    result = CliRunner().invoke(
        run, [str(_spec_file(tmp_path, "columns")), "--out", str(tmp_path / "r.h5"), "--profile-start"]
    )
    assert result.exit_code == 0, result.output
    phases = [
        "interpreter, CLI imports",
        "read and check the spec",
        "import warp",
        "build the engine model",
        "first output (t = 0); the first step follows",
    ]
    for phase in phases:
        assert phase in result.stderr
    assert "first step" in result.stdout and "s of CPU time" in result.stdout
