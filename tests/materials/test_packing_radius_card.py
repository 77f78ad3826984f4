"""particle_model.packing_radius: a gapped body packed between the physical and the contact radius."""

import json
from importlib.resources import files

import pytest

from materials import CardError, Library, MaterialCard

POT = "sunflower-pot-50"


@pytest.fixture(scope="module")
def gapped_dict():
    data = json.loads(files("materials").joinpath("builtin", f"{POT}@2.0.0.json").read_text())
    data.pop("content_hash", None)
    return data


def _card(data: dict, **particle_model) -> MaterialCard:
    d = json.loads(json.dumps(data))
    d["particle_model"].update(particle_model)
    return MaterialCard.model_validate(d)


def test_no_packing_radius_is_left_out_of_the_json_so_released_hashes_stay():
    lib = Library()
    for version in ("1.0.0", "2.0.0"):
        card = lib.resolve(f"{POT}@{version}")
        assert "packing_radius" not in card.model_dump(mode="json")["particle_model"]


def test_packing_radius_round_trips_and_scales_with_the_contact_radius(gapped_dict):
    card = _card(gapped_dict, packing_radius=0.00106, contact_radius=0.00107)
    again = MaterialCard.model_validate(json.loads(card.model_dump_json()))
    assert again.particle_model.packing_radius == 0.00106
    assert again.content_hash == card.content_hash
    pm = card.particle_model
    assert pm.packing_radius_for(0.002, 0.00214) == pytest.approx(0.00212)
    assert _card(gapped_dict).particle_model.packing_radius_for(0.002, 0.0022) is None


@pytest.mark.parametrize(
    "fields, words",
    [
        (dict(packing_radius=0.001), "allowed particle_radius"),
        (dict(packing_radius=0.0012), "<= contact_radius"),
        (dict(packing_radius=0.00105, assembly="touching"), "'gapped' only"),
        (dict(packing_radius=-1.0), "packing_radius"),
    ],
)
def test_bad_packing_radius_is_refused_naming_the_field(gapped_dict, fields, words):
    with pytest.raises((CardError, ValueError)) as err:
        _card(gapped_dict, **fields)
    assert "packing_radius" in str(err.value) and words in str(err.value)


def test_changing_the_radii_scales_the_packing_radius_with_the_contact_radius(gapped_dict):
    card = _card(gapped_dict, packing="random", contact_radius=0.001065, packing_radius=0.00106)
    pm = card.particle_model
    bigger = card.derive({"particle_model.particle_radius": 0.002}, version="3.0.1", note="coarser pot")
    assert bigger.particle_model.contact_radius == pytest.approx(2 * pm.contact_radius)
    assert bigger.particle_model.packing_radius == pytest.approx(2 * pm.packing_radius)
    wider = card.derive({"particle_model.contact_radius": 0.00107}, version="3.0.1", note="wider bonds")
    scaled = pm.packing_radius * 0.00107 / pm.contact_radius
    assert wider.particle_model.packing_radius == pytest.approx(scaled)
    recorded = {c.path for c in bigger.derivation.changes}
    assert "particle_model.packing_radius" in recorded
