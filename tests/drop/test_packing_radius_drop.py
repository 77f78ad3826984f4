"""The drop's packing radius: from the card (scaled with the contact radius), or --packing-radius-mm."""

import pytest

from materials import Library
from workbench.drop import DropConfig
from workbench.drop.setup import DropError, resolve

POT = "sunflower-pot-50@2.0.0"


@pytest.fixture(scope="module")
def card():
    base = Library().resolve(POT)
    return base.derive({"particle_model.contact_radius": 0.00107}, version="2.0.9", note="test").model_copy(
        update={"particle_model": base.particle_model.model_copy(
            update={"contact_radius": 0.00107, "packing_radius": 0.00106, "packing": "random"})}
    )


def test_card_packing_radius_is_used_and_scaled_with_the_particle_radius(card):
    rd = resolve(DropConfig(card=card))
    assert rd.packing_radius == pytest.approx(0.00106)
    rd2 = resolve(DropConfig(card=card, particle_radius_mm=2.0))  # contact radius keeps its ratio
    assert rd2.contact_radius == pytest.approx(0.00214) and rd2.packing_radius == pytest.approx(0.00212)


def test_without_a_packing_radius_a_gapped_pot_packs_at_the_contact_radius():
    rd = resolve(DropConfig(card=POT))
    assert rd.assembly == "gapped" and rd.packing_radius == rd.contact_radius
    touching = resolve(DropConfig(card=POT, assembly="touching"))
    assert touching.packing_radius == touching.particle_radius


@pytest.mark.parametrize("mm", [1.0, 1.2])
def test_a_packing_radius_outside_particle_to_contact_radius_is_refused_naming_the_option(mm):
    with pytest.raises(DropError, match="packing_radius_mm") as err:
        resolve(DropConfig(card=POT, packing_radius_mm=mm))
    assert "allowed" in str(err.value)


def test_a_packing_radius_on_a_touching_pot_is_refused():
    with pytest.raises(DropError, match="packing_radius_mm: applies to assembly 'gapped' only"):
        resolve(DropConfig(card=POT, assembly="touching", packing_radius_mm=1.05))
