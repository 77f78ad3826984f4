"""`workbench calibrate`: bad input is refused before any simulation, with the field named."""

from __future__ import annotations

from click.testing import CliRunner
from runfns import factors_toml

from workbench.cli.main import main

PLAN = """
base_card = "sunflower-pot-50@1.0.0"
new_version = "1.1.0"

[drop]
particle_radius_mm = 3.0
""" + factors_toml("X2", "X4", "X9")


def _invoke(args):
    return CliRunner().invoke(main, ["calibrate", *args])


def test_plan_and_example_are_exclusive(tmp_path):
    plan = tmp_path / "p.toml"
    plan.write_text(PLAN)
    result = _invoke([str(plan), "--example", "paper"])
    assert result.exit_code == 2 and "either PLAN or --example" in result.output
    assert _invoke([]).exit_code == 2


def test_unknown_example_lists_the_shipped_ones():
    result = _invoke(["--example", "nope"])
    assert result.exit_code == 2 and "'paper'" in result.output


def test_unknown_parameter_path_fails_before_running(tmp_path):
    plan = tmp_path / "p.toml"
    plan.write_text(PLAN.replace("static_friction", "static_fiction"))
    out = tmp_path / "out"
    result = _invoke([str(plan), "--out", str(out), "--library", str(tmp_path / "lib")])
    assert result.exit_code == 2
    assert "factors[0].path" in result.output and "static_fiction" in result.output
    assert not out.exists()  # nothing was started


def test_bad_drop_setting_fails_before_running(tmp_path):
    plan = tmp_path / "p.toml"
    text = PLAN.replace("[drop]\n", "[drop]\nafter_impact_ms = -1.0\n")
    plan.write_text(text)
    result = _invoke([str(plan), "--out", str(tmp_path / "out"), "--library", str(tmp_path / "lib")])
    assert result.exit_code == 2 and "drop.after_impact_ms" in result.output


def test_workers_and_scheduler_are_exclusive(tmp_path):
    plan = tmp_path / "p.toml"
    plan.write_text(PLAN)
    result = _invoke([str(plan), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert result.exit_code == 2 and "not both" in result.output
