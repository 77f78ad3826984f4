"""Property: no impact study made from the shipped example by changing one value ends in a traceback.

`workbench impact run STUDY --json` runs in-process (exceptions not caught) with the run itself replaced by
its complete validation, `plan_study` (cards, parts, the condition grid, the aim of every condition, the
output folder: every check before anything is simulated). A refusal exits 2 and names the changed field;
an accepted study is planned (the stand-in then stops the command, which reports exit 1). The example's
grid is cut to one height and one tilt and its first part, so the aim check stays quick. Parts are named
by their name in the messages (`parts.jaw-4deg: ...`), which counts as naming `parts[0]`."""

from __future__ import annotations

import tempfile
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from property_mutations import SETTINGS, Mutation, mutations, names_field, to_toml

from workbench.cli.impact import impact

EXAMPLES = Path(__file__).resolve().parents[2] / "workbench" / "impact" / "examples"
BASE = tomllib.loads((EXAMPLES / "duckbill_jaw_angle.toml").read_text())
BASE["conditions"].update(drop_height_mm=[100.0], tilt_deg=[0.0])
BASE["parts"] = BASE["parts"][:1]


class Planned(Exception):
    """Raised by the stand-in for `run_study` once the study is planned: the command reports it as a
    failed run (exit 1, `the impact study failed: Planned: ...`), so no result format is assumed."""


@pytest.fixture(autouse=True)
def _plan_only(monkeypatch):
    """`run_study` replaced by `plan_study`: every check, no simulation."""
    import workbench.impact as impact_pkg
    from workbench.impact.study import plan_study

    def plan_only(study, out, library=None, pot_card=None, **_):
        plan = plan_study(study, out, library, pot_card=pot_card)
        raise Planned(f"{len(plan.points)} points planned")

    monkeypatch.setattr(impact_pkg, "run_study", plan_only)


def check_study(m: Mutation) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        study = folder / "study.toml"
        study.write_text(to_toml(m.data))
        args = ["run", str(study), "--json", "--out", str(folder / "out"), "--library", str(folder / "lib")]
        result = CliRunner().invoke(impact, args, catch_exceptions=False)
        assert result.exit_code in (1, 2), result.output
        if result.exit_code == 2:
            assert "error:" in result.output
            named = m.path[:1] == ("parts",) and len(m.path) > 1 and isinstance(m.path[1], int)
            part = (f"parts.{BASE['parts'][m.path[1]]['name']}",) if named else ()
            assert names_field(result.output, m, part), f"{m!r}: no field named:\n{result.output}"
            return
        assert "Planned: " in result.output and " points planned" in result.output, result.output


def test_the_example_plans():
    check_study(Mutation(BASE, (), "none"))


@settings(max_examples=15, **SETTINGS)
@given(mutations(BASE, skip=lambda path: path[-1] == "name" and path[0] == "study"))
def test_example_study_one_value_changed(m):
    check_study(m)
