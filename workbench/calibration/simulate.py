"""One design point, one simulation: the point function the calibration's workers run.

``simulate(card, drop: dict, seed, measurement_model, device) -> {"response": N, "summary": dict}`` is
the simulation of one point; the default, :func:`drop_response`, is ``workbench.drop.run_drop`` read
under the plan's measurement model. :class:`PointSimulator` wraps it for the executor: it derives the
point's card from the base card and the point's factor values.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

from workbench.calibration.files import json_default

__all__ = ["PointSimulator", "ResponsesSimulator", "check_drop", "drop_response", "response_from_summary"]


def response_from_summary(summary: dict[str, Any], measurement_model: str) -> float:
    """The peak force (N) of a drop summary under ``measurement_model``."""
    peaks = summary.get("peak_force_N")
    if not isinstance(peaks, dict) or measurement_model not in peaks:
        raise KeyError(
            f"the drop summary has no peak_force_N[{measurement_model!r}]; it has {sorted(summary)}"
        )
    value = peaks[measurement_model]
    if isinstance(value, dict):  # tekscan: statistics over frame phases
        value = value.get("mean", value.get("value"))
    return float(value)


def drop_response(card, drop: dict[str, Any], seed: int, measurement_model: str, device: str) -> dict:
    """One drop simulation of ``card``: ``{"response": peak force N, "summary": the drop summary}``."""
    from workbench.devices import quiet_warp
    from workbench.drop import DropConfig, run_drop

    quiet_warp()  # workers share stdout, which carries the --json summary
    config = DropConfig(card=card, seed=seed, **drop)
    result = run_drop(config, device=device, progress=False)
    summary = json.loads(json.dumps(result.summary, default=json_default))
    return {"response": response_from_summary(summary, measurement_model), "summary": summary}


def check_drop(card, plan, library) -> Any:
    """Validate the plan's drop settings before any simulation; returns the resolved plate card.

    The plate card is resolved here, in the user's library, and travels to the workers with the base
    card, so workers (on a Dask cluster too) need no access to that library.
    """
    from pydantic import ValidationError

    from workbench.calibration.errors import PlanError
    from workbench.drop import DropConfig, DropError, resolve

    try:
        config = DropConfig(card=card, seed=plan.seed, **plan.drop)
        resolved = resolve(config, library)
    except ValidationError as err:
        problems = [
            (".".join(["drop", *(str(p) for p in e["loc"])]), e["msg"])
            for e in err.errors(include_url=False)
        ]
        raise PlanError(problems) from None
    except DropError as err:
        raise PlanError([("drop", str(err))]) from None
    return resolved.plate


class PointSimulator:
    """Picklable point function: derives the card of a point and simulates it (runs in the workers).

    A point is ``{"values": {factor: value}, "seed": int, "context": {...}}``; the context names the
    card paths of each factor (``paths``), the new version and the drop settings.
    """

    def __init__(self, card_json: str, simulate: Callable, device: str, plate_json: str | None = None):
        self.card_json = card_json
        self.simulate = simulate
        self.device = device
        self.plate_json = plate_json

    def __call__(self, point: dict) -> dict:
        from materials import MaterialCard

        base = MaterialCard.from_json(self.card_json)
        ctx = point["context"]
        changes = {p: v for name, v in point["values"].items() for p in ctx["paths"][name]}
        card = base.derive(changes, version=ctx["version"], note="calibration design point")
        drop = dict(ctx["drop"])
        if self.plate_json is not None:
            drop["plate_card"] = MaterialCard.from_json(self.plate_json)
        out = self.simulate(card, drop, point["seed"], ctx["measurement_model"], self.device)
        response = float(out["response"])
        if not math.isfinite(response):
            raise ValueError(f"the simulation gave a non-finite response {response!r}")
        return out


class ResponsesSimulator:
    """Picklable point function of a calibration with several targets: derives the point's card and
    evaluates every target's response at the point's seed (targets reading the same simulation, equal
    ``ResolvedTarget.eval_key``, share one evaluation).

    ``evaluations``: ``(target names, function, response, surface, measurement_model, settings)`` per
    distinct simulation; the drop force gets the plan's ``[drop]`` (from the point's context) with the
    resolved plate card. Returns ``{"response": the first target's value, "targets": {name: value}}``.
    """

    def __init__(self, card_json: str, evaluations: list[tuple], device: str, plate_json: str | None = None):
        self.card_json = card_json
        self.evaluations = evaluations
        self.device = device
        self.plate_json = plate_json

    def __call__(self, point: dict) -> dict:
        from materials import MaterialCard

        base = MaterialCard.from_json(self.card_json)
        ctx = point["context"]
        changes = {p: v for name, v in point["values"].items() for p in ctx["paths"][name]}
        card = base.derive(changes, version=ctx["version"], note="calibration design point")
        values: dict[str, float] = {}
        for names, fn, response, surface, model, settings in self.evaluations:
            if response == "drop_force":
                settings = dict(ctx["drop"])
                if self.plate_json is not None:
                    settings["plate_card"] = MaterialCard.from_json(self.plate_json)
            v = float(fn(card, dict(settings), point["seed"], surface=surface, measurement_model=model,
                         device=self.device))
            if not math.isfinite(v):
                raise ValueError(f"response {response!r} on {surface} gave a non-finite value {v!r}")
            values.update({n: v for n in names})
        first = next(iter(values.values()))
        return {"response": first, "targets": values}
