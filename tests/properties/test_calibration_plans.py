"""Property: no calibration plan made from the shipped `paper.toml` by changing one value ends in a
traceback. The validation path of `workbench calibrate` runs on it: `parse_plan` (the plan's own
checks), then the runner's checks before any simulation (`CalibrationRunner`: the base card, the factor
paths against it, the new version, the target and the drop settings). A refusal is a `PlanError` whose
problems name the changed field; nothing is written."""

from __future__ import annotations

import tempfile
import tomllib
from pathlib import Path

from hypothesis import given, settings
from property_mutations import SETTINGS, Mutation, mutations, names_field

from materials import Library
from workbench.calibration.plan import PlanError, example_path, parse_plan
from workbench.calibration.runner import CalibrationRunner

PAPER = tomllib.loads(Path(example_path("paper")).read_text())


def _skip(path) -> bool:
    return path[-1] in ("note", "description", "label")  # free text


def validate(data: dict, folder: Path) -> None:
    plan = parse_plan(data, "plan.toml")
    CalibrationRunner(plan, folder / "out", library=Library(folder / "lib"))


def test_the_shipped_plan_passes():
    with tempfile.TemporaryDirectory() as tmp:
        validate(PAPER, Path(tmp))


@settings(max_examples=80, **SETTINGS)
@given(mutations(PAPER, skip=_skip))
def test_paper_plan_one_value_changed(m: Mutation):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        try:
            validate(m.data, folder)
        except PlanError as exc:
            text = "\n".join(f"{f}: {msg}" for f, msg in exc.problems)
            assert exc.problems and names_field(text, m), f"{m!r}: no problem names the field:\n{text}"
        assert not (folder / "out").exists()
