"""`workbench materials show/validate/diff/export` with a card's measurements."""

import json
import math
import re

import pytest
from click.testing import CliRunner

from materials import Library
from workbench.cli.main import main

POT = "sunflower-pot-50"


@pytest.fixture
def run(tmp_path):
    lib_dir = tmp_path / "lib"

    def invoke(*args, code=0):
        result = CliRunner().invoke(main, ["materials", "--library", str(lib_dir), *args])
        assert result.exit_code == code, result.output + (result.stderr or "")
        return result

    return invoke


def test_show_lists_the_measurements_as_a_table(run):
    out = run("show", f"{POT}@3.0.0").output
    header = next(line for line in out.splitlines() if line.strip().startswith("name") and "quantity" in line)
    for col in ("name", "quantity", "surface", "data", "mean", "std error", "interval", "model", "source"):
        assert col in header
    row = next(line for line in out.splitlines() if line.strip().startswith("restitution_steel "))
    se = (0.27 - 0.18) / math.sqrt(12)
    cells = re.split(r"\s{2,}", row.strip())
    assert cells[:4] == ["restitution_steel", "restitution", "q235-steel", "range 0.18 .. 0.27"]
    assert cells[4:7] == ["0.225", f"{se:.4g}", "0.18 .. 0.27"]
    assert cells[7].startswith("camera_marked_point") and "eq. 5" in cells[8]
    force = next(line for line in out.splitlines() if line.strip().startswith("drop_force_steel_stemless"))
    assert "replicates 9.87, 10.78, 10.65, 11.01, 10.51 N" in force and "10.56 N" in force
    # a card without measurements shows no such table
    assert "measurements:" not in run("show", f"{POT}@2.0.0").output


def test_show_json_includes_the_measurements(run):
    data = json.loads(run("show", f"{POT}@3.0.0", "--json").output)
    names = [m["name"] for m in data["measurements"]]
    assert names[0] == "drop_force_steel" and len(names) == len(set(names)) == 6
    assert data["measurements"][4]["range"] == [0.73, 0.85]
    assert "measurements" not in json.loads(run("show", f"{POT}@2.0.0", "--json").output)


def test_validate_export_and_diff_with_measurements(run, tmp_path):
    card = Library(tmp_path / "scratch").resolve(f"{POT}@3.0.0")
    path = tmp_path / "pot3.json"
    path.write_text(card.to_json(), encoding="utf-8")
    assert f"valid: {POT}@3.0.0 sha256 {card.content_hash}" in run("validate", str(path)).output

    data = json.loads(card.to_json(with_hash=False))
    data["version"] = "3.0.1"
    data["measurements"][2]["range"] = [0.27, 0.18]
    data["measurements"][3]["surface"] = "glass-plate"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data), encoding="utf-8")
    problems = json.loads(run("validate", str(bad), "--json", code=1).output)["problems"]
    assert [p["path"] for p in problems] == ["measurements.2.range"]
    data["measurements"][2]["range"] = [0.18, 0.28]
    bad.write_text(json.dumps(data), encoding="utf-8")
    problems = json.loads(run("validate", str(bad), "--json", code=1).output)["problems"]
    assert [p["path"] for p in problems] == ["measurements.3.surface"] and "glass-plate" in problems[0][
        "message"
    ]

    exported = json.loads(run("export", POT, "--format", "json").output)
    assert exported["measurements"] == card.to_dict()["measurements"]
    assert "friction_substrate" in run("export", POT, "--format", "table").output

    changes = json.loads(run("diff", f"{POT}@2.0.0", f"{POT}@3.0.0", "--json").output)["changes"]
    by_path = {c["path"]: (c["a"], c["b"]) for c in changes}
    assert set(by_path) == {"version", "description", "provenance.notes", "measurements"}
    assert by_path["measurements"][0] == "<absent>" and len(by_path["measurements"][1]) == 6
    data["measurements"][3]["surface"] = POT
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(data), encoding="utf-8")
    out = run("diff", f"{POT}@3.0.0", str(edited)).output
    assert "measurements.2.range.1: 0.27 -> 0.28" in out and "version: '3.0.0' -> '3.0.1'" in out
