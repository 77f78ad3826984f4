"""Compare a simulated response with the measurement a material card carries (`card.measurements`).

    from workbench.measurements import compare
    row = compare(card, "restitution", "q235-steel", simulated=0.24, model="camera_marked_point")
    row["inside"], row["relative_error_pct"]

Studies (drop, rebound, incline) call this so they all judge agreement the same way: `inside` is
"within the measurement's interval" (its range where the source gives one, else mean +- 2 standard
errors; see `materials.card.Measurement`).
"""

from __future__ import annotations

import math
from typing import Any

from materials import MaterialCard
from materials.card import MEASURED_QUANTITIES, MEASUREMENT_MODELS


def compare(
    card: MaterialCard,
    quantity: str,
    surface: str,
    simulated: float,
    model: str | None = None,
    name: str | None = None,
) -> dict[str, Any] | None:
    """The card's measurement of `quantity` on `surface` next to a simulated value; None if the card has none.

    quantity: 'peak_impact_force' (N) | 'restitution' | 'static_friction'; surface: card name of what
    the body hits or rests on ('name@version' accepted). simulated: the simulated value, unit of the
    quantity. model: how the simulated value was read ('tekscan', 'camera_marked_point', ...); recorded
    with `same_model` (does it match how the test read it), None when not given. name: a measurement
    by name (e.g. 'drop_force_steel_stemless') instead of the first one listed for quantity and surface.

    Returns a JSON-able dict: `name`, `quantity`, `surface`, `unit`, `measured` {`mean`, `range`
    ([low, high] or None), `replicates` (list or None), `standard_error` (or None), `interval` ([low,
    high] or None)}, `simulated`, `inside` (simulated within the interval; None without an interval),
    `relative_error_pct` (100 (simulated - mean) / mean, signed), `measurement_model`, `source`,
    `simulated_model`, `same_model`. A bad argument raises ValueError naming it.
    """
    if quantity not in MEASURED_QUANTITIES:
        raise ValueError(f"quantity: {quantity!r} is not one of {', '.join(MEASURED_QUANTITIES)}")
    if isinstance(simulated, bool) or not isinstance(simulated, int | float) or not math.isfinite(simulated):
        raise ValueError(f"simulated: {simulated!r} is not a finite number")
    if model is not None and model not in MEASUREMENT_MODELS[quantity]:
        allowed = ", ".join(MEASUREMENT_MODELS[quantity])
        raise ValueError(f"model: {model!r} does not read a {quantity}; allowed: {allowed}")
    if name is None:
        m = card.measurement(quantity, surface)
    else:
        m = card.measurement_named(name)
        if m is None:
            known = ", ".join(x.name for x in card.measurements) or "none"
            raise ValueError(f"name: {card.ref} has no measurement {name!r}; it has: {known}")
        if (m.quantity, m.surface) != (quantity, surface.partition("@")[0]):
            raise ValueError(
                f"name: measurement {name!r} of {card.ref} is a {m.quantity} on {m.surface}, "
                f"not a {quantity} on {surface}"
            )
    if m is None:
        return None
    simulated = float(simulated)
    interval = m.interval
    mean = m.mean
    return {
        "name": m.name,
        "quantity": m.quantity,
        "surface": m.surface,
        "unit": m.unit,
        "measured": {
            "mean": mean,
            "range": list(m.range) if m.range is not None else None,
            "replicates": list(m.replicates) if m.replicates is not None else None,
            "standard_error": m.standard_error,
            "interval": list(interval) if interval is not None else None,
        },
        "simulated": simulated,
        "inside": None if interval is None else bool(interval[0] <= simulated <= interval[1]),
        "relative_error_pct": 100.0 * (simulated - mean) / mean,
        "measurement_model": m.measurement_model,
        "source": m.source,
        "simulated_model": model,
        "same_model": None if model is None else model == m.measurement_model,
    }
