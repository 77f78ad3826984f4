"""The surface a bulk test's pot meets: a card resolved against the library, the pot's own card for a block
of pot substrate, and the card's measurement of the test's quantity on it.

A substrate block is modelled as a rigid plane wall whose material is the pot card: the block is much
larger and heavier than one particle contact and is glued down (in a ring knife for the incline), so it
neither moves nor deforms as a body, and what the paper's substrate test exercises is the pot-pot contact
law: the card's pot-pot restitution, friction and rolling friction and the Hertz E* of pot on pot (a wall
of the pot's E and nu, R* = R of the sphere). The engine's plane wall takes a material like any sphere,
so the pot-pot interaction entry applies unchanged.
"""

from __future__ import annotations

from materials import CardError, Library, MaterialCard
from materials.versions import parse_ref
from workbench.drop.setup import DropError
from workbench.measurements import compare

#: the paper's steel plate, the default surface
DEFAULT_SURFACE = "q235-steel"


def resolve_pot(card: str | MaterialCard, library: Library, field: str = "card") -> MaterialCard:
    """The pot card (DropError naming ``field`` when it cannot be resolved)."""
    if isinstance(card, MaterialCard):
        return card
    try:
        return library.resolve(card)
    except CardError as err:
        raise DropError(f"{field}: cannot resolve {card!r}: {err}") from None


def surface_card(
    pot: MaterialCard, surface: str | MaterialCard | None, library: Library, field: str = "plate_card"
) -> MaterialCard:
    """The surface's card: ``surface`` resolved in ``library`` (None: q235-steel); the pot card itself
    when ``surface`` names the pot (its name, or its name at the pot's own version), so the block and the
    pot are one material. DropError naming ``field`` when it cannot be resolved or has no interaction
    with the pot."""
    if isinstance(surface, MaterialCard):
        card = surface
    else:
        ref = surface or DEFAULT_SURFACE
        try:
            name, version = parse_ref(ref)
        except CardError as err:
            raise DropError(f"{field}: {err}") from None
        if name == pot.name and version in (None, pot.version):
            card = pot
        else:
            try:
                card = library.resolve(ref)
            except CardError as err:
                raise DropError(f"{field}: no surface card {ref!r}: {err}") from None
    try:
        pot.interaction(card)
    except CardError as err:
        raise DropError(f"{field}: no interaction between {pot.ref} and {card.ref}: {err}") from None
    return card


def measured(pot: MaterialCard, quantity: str, surface: MaterialCard):
    """The pot card's measurement of ``quantity`` on ``surface`` (materials.Measurement) or None."""
    finder = getattr(pot, "measurement", None)
    return finder(quantity, surface.name) if finder is not None else None


def comparison(pot: MaterialCard, quantity: str, surface: MaterialCard, simulated: float | None, model: str):
    """``workbench.measurements.compare`` of a simulated value with the card's measurement (dict or None;
    None also when nothing was simulated)."""
    if simulated is None:
        return None
    return compare(pot, quantity, surface.name, simulated, model=model)
