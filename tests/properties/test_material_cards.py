"""Property: no material card made from a built-in card by changing one value ends in a traceback.

`workbench materials validate CARD --json` runs in-process (exceptions not caught): it reports the card
valid (exit 0), or invalid (exit 1, the command's status for an invalid card) with problems whose paths
name the changed field. A card it accepts loads with `load_card` and round-trips through its JSON."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from property_mutations import SETTINGS, Mutation, mutations, names_field

from materials import MaterialCard, load_card
from workbench.cli.materials import materials

BUILTIN = Path(__file__).resolve().parents[2] / "materials" / "builtin"


def _card(name: str) -> dict:
    data = json.loads((BUILTIN / name).read_text())
    data.pop("content_hash", None)  # else every change is refused for the hash alone
    return data


CARDS = {name: _card(name) for name in ("sunflower-pot-50@2.0.0.json", "q235-steel@1.0.0.json")}


def _skip(path) -> bool:
    # free text and provenance lists: any string is allowed there, so a change cannot be refused
    return any(p in ("note", "description", "notes", "provenance", "calibration", "derivation") for p in path)


def check_card(m: Mutation) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "card.json"
        path.write_text(json.dumps(m.data, allow_nan=True))
        result = CliRunner().invoke(
            materials, ["--library", str(Path(tmp) / "lib"), "validate", str(path), "--json"],
            catch_exceptions=False,
        )
        assert result.exit_code in (0, 1), result.output
        report = json.loads(result.output[result.output.index("{") :])
        assert report["valid"] == (result.exit_code == 0)
        if not report["valid"]:
            text = "\n".join(f"{p['path']}: {p['message']}" for p in report["problems"])
            assert report["problems"] and names_field(text, m), f"{m!r}: no problem names the field:\n{text}"
            return
        card = load_card(path)
        assert MaterialCard.from_json(card.to_json()).content_hash == card.content_hash


@pytest.mark.parametrize("name", sorted(CARDS))
def test_builtin_cards_validate(name):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "card.json"
        path.write_text(json.dumps(CARDS[name]))
        result = CliRunner().invoke(materials, ["validate", str(path), "--json"], catch_exceptions=False)
    assert result.exit_code == 0, result.output


@settings(max_examples=60, **SETTINGS)
@given(mutations(CARDS["sunflower-pot-50@2.0.0.json"], skip=_skip))
def test_pot_card_one_value_changed(m):
    check_card(m)


@settings(max_examples=30, **SETTINGS)
@given(mutations(CARDS["q235-steel@1.0.0.json"], skip=_skip))
def test_steel_card_one_value_changed(m):
    check_card(m)
