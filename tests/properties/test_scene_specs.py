"""Property: no scene spec made from a shipped example by changing one value ends in a traceback.

`workbench run SPEC --check` runs in-process (click's CliRunner, exceptions not caught, so a traceback
fails the test): a refusal exits 2 and names the changed field; an accepted spec is valid. The two-sphere
scene (shortened to 2 ms) is also run for real when it is accepted and small: it finishes (exit 0, a
result file `read_results` accepts) or fails with exit 1 and a message, leaving no file behind."""

from __future__ import annotations

import json
import math
import os
import tempfile
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from property_mutations import SETTINGS, Mutation, mutations, names_field

from workbench.cli.run import run

SCENES = Path(__file__).resolve().parents[2] / "workbench" / "examples" / "scenes"
#: a real run only for accepted specs this small
RUN_MAX_STEPS = 2000
RUN_MAX_PARTICLES = 10


def example(name: str) -> dict:
    data = tomllib.loads((SCENES / name).read_text())
    for wall in data.get("walls", []):  # the specs are written elsewhere: mesh paths made absolute
        if "file" in wall:
            wall["file"] = str((SCENES / wall["file"]).resolve())
    if name == "two_spheres.toml":
        data["simulation"].update(duration=0.002, output_interval=0.001)
    return data


BASES = {
    name: example(name)
    for name in ("two_spheres.toml", "bonded_column.toml", "duckbill_jaws.toml", "pot_drop.toml")
}


def _invoke(args: list) -> object:
    return CliRunner().invoke(run, [str(a) for a in args], catch_exceptions=False)


def _write(folder: Path, data: dict) -> Path:
    spec = folder / "spec.json"
    spec.write_text(json.dumps(data, allow_nan=True))
    return spec


def check_mutation(m: Mutation, real_run: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spec = _write(folder, m.data)
        result = _invoke([spec, "--check", "--json"])
        assert result.exit_code in (0, 2), result.output
        if os.environ.get("H1_STATS"):
            print("STAT", m.kind, m.field, result.exit_code)
        if result.exit_code == 2:
            assert "error:" in result.output
            assert names_field(result.output, m), f"{m!r}: the message names no such field:\n{result.output}"
            return
        plan = json.loads(result.output[result.output.index("{") :])
        assert plan["ok"] and plan["check"] and math.isfinite(plan["time_step_s"]) and plan["time_step_s"] > 0
        small = plan["step_count"] <= RUN_MAX_STEPS and plan["particle_count"] <= RUN_MAX_PARTICLES
        if not (real_run and small):
            return
        out = folder / "result.h5"
        done = _invoke([spec, "--out", out])
        assert done.exit_code in (0, 1), done.output
        left = sorted(p.name for p in folder.iterdir())
        if done.exit_code == 0:
            from workbench.results import read_results

            res = read_results(out)
            assert len(res.time) >= 1 and left == ["result.h5", "spec.json"]
        else:
            assert "error:" in done.output and left == ["spec.json"], (done.output, left)


@pytest.mark.parametrize("name", sorted(BASES))
def test_examples_are_accepted(name):
    with tempfile.TemporaryDirectory() as tmp:
        result = _invoke([_write(Path(tmp), BASES[name]), "--check"])
    assert result.exit_code == 0, result.output


@settings(max_examples=100, **SETTINGS)
@given(mutations(BASES["two_spheres.toml"]))
def test_two_spheres_one_value_changed(m):
    check_mutation(m, real_run=True)


@settings(max_examples=60, **SETTINGS)
@given(mutations(BASES["bonded_column.toml"]))
def test_bonded_column_one_value_changed(m):
    check_mutation(m, real_run=False)


@settings(max_examples=50, **SETTINGS)
@given(mutations(BASES["duckbill_jaws.toml"]))
def test_duckbill_jaws_one_value_changed(m):
    check_mutation(m, real_run=False)


@settings(max_examples=12, **SETTINGS)
@given(mutations(BASES["pot_drop.toml"]))
def test_pot_drop_one_value_changed(m):
    check_mutation(m, real_run=False)


@settings(max_examples=15, **SETTINGS)
@given(st.sampled_from(range(12)), st.sampled_from(range(12)))
def test_bonded_column_coincident_spheres_are_refused_naming_both(i, j):
    data = json.loads(json.dumps(BASES["bonded_column.toml"]))
    if i == j:
        return
    data["spheres"]["position"][j] = list(data["spheres"]["position"][i])
    with tempfile.TemporaryDirectory() as tmp:
        result = _invoke([_write(Path(tmp), data), "--check"])
    a, b = sorted((i, j))
    assert result.exit_code == 2
    expected = f"spheres.position[{a}] and spheres.position[{b}]: the spheres have the same centre"
    assert expected in result.output
