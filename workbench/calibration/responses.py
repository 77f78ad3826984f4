"""The responses a calibration target can name: a response is a function of (card, settings, seed).

``fn(card, settings: dict, seed: int, *, surface: str, measurement_model: str, device: str) -> float``:
one simulation of the derived ``card`` with packing seed ``seed``, read under ``measurement_model``
against the partner material ``surface`` (a card name). ``settings`` is the study's settings as the
plan gives them (``[drop]`` for the drop force, the target's ``settings`` table otherwise).

:data:`RESPONSES` is the one place where responses are wired in: name -> function, ``None`` for a
response whose study is not in this build (a plan naming it is refused with a clear error).
:data:`QUANTITIES` says which measured quantity (``materials.card.MEASURED_QUANTITIES``) each response
is compared with. Tests and extensions add stand-ins through :func:`register_response`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = [
    "QUANTITIES", "RESPONSES", "UNAVAILABLE", "drop_force", "friction", "register_response",
    "response_function", "restitution",
]


def drop_force(card, settings: dict[str, Any], seed: int, *, surface: str, measurement_model: str,
               device: str) -> float:
    """The peak impact force (N) of one drop of ``card`` (``workbench.drop.run_drop``) onto the plate in
    ``settings["plate_card"]`` (resolved by the runner; ``surface`` names it)."""
    from workbench.calibration.simulate import drop_response

    return float(drop_response(card, settings, seed, measurement_model, device)["response"])


def restitution(card, settings: dict[str, Any], seed: int, *, surface: str, measurement_model: str,
                device: str) -> float:
    """The pot's restitution on ``surface`` (``workbench rebound``: the substrate is the block of the pot's
    material), read under ``measurement_model`` (``camera_marked_point`` or ``mass_centre``)."""
    from workbench.bulk_tests.rebound import rebound_config, run_rebound

    cfg = rebound_config(**{**settings, "card": card, "plate_card": surface, "seed": seed, "device": device})
    s = run_rebound(cfg, progress=False).summary
    value = s["restitution_by_model"].get(measurement_model, s["restitution_coefficient"])
    if value is None:
        raise RuntimeError("the rebound ended before the pot left the surface; raise after_impact_ms")
    return float(value)


def friction(card, settings: dict[str, Any], seed: int, *, surface: str, measurement_model: str,
             device: str) -> float:
    """The pot's static friction on ``surface``: tan of the slide-onset angle of ``workbench incline``."""
    from workbench.bulk_tests.incline import InclineConfig, run_incline

    cfg = InclineConfig(**{**settings, "card": card, "surface": surface, "seed": seed, "device": device})
    return float(run_incline(cfg, progress=False).summary["friction_coefficient"])


#: response name -> function (None: the study is not available in this build)
RESPONSES: dict[str, Callable[..., float] | None] = {
    "drop_force": drop_force,
    "restitution": restitution,  # workbench rebound: restitution of the pot on `surface`
    "friction": friction,  # workbench incline: static friction of the pot on `surface`
}

#: response name -> the measured quantity it is compared with (materials.card.MEASURED_QUANTITIES)
QUANTITIES: dict[str, str] = {
    "drop_force": "peak_impact_force",
    "restitution": "restitution",
    "friction": "static_friction",
}

#: why a response of RESPONSES is None (every response of this build is available)
UNAVAILABLE: dict[str, str] = {}


def register_response(name: str, fn: Callable[..., float], quantity: str) -> None:
    """Add (or replace) response ``name``: ``fn`` (module level, so worker processes can import it),
    compared with measurements of ``quantity``."""
    from materials.card import MEASURED_QUANTITIES

    if quantity not in MEASURED_QUANTITIES:
        raise ValueError(f"quantity {quantity!r} is not one of {sorted(MEASURED_QUANTITIES)}")
    RESPONSES[name] = fn
    QUANTITIES[name] = quantity


def response_function(name: str) -> Callable[..., float]:
    """The function of response ``name``; ValueError saying why when it is unknown or not available."""
    if name not in RESPONSES:
        raise ValueError(f"{name!r} is not a response; choose from {', '.join(RESPONSES)}")
    fn = RESPONSES[name]
    if fn is None:
        raise ValueError(f"response {name!r}: {UNAVAILABLE.get(name, 'not available in this build')}")
    return fn
