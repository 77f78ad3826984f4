"""The plan's targets resolved against the base card: data, uncertainty, surface, how to read a run.

:func:`resolve_targets` turns ``plan.target_specs`` (``[[targets]]``, or the single ``[target]``) into
:class:`ResolvedTarget` records: ``measurement = "NAME"`` takes the base card's measurement; the single
``[target]`` takes the card's drop target (its value, replicates and plate) unless ``value_N`` is
given. Mean and standard error follow ``materials.card.Measurement`` (replicates: mean and sample sd /
sqrt(n); a range: its mid and (high - low) / sqrt(12), the sd of a uniform distribution over it; a
value: its ``standard_uncertainty``). Errors are ``PlanError`` naming ``targets[i].<field>``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

__all__ = ["ResolvedTarget", "resolve_targets"]


@dataclass(frozen=True)
class ResolvedTarget:
    """One target with its data (unit of the quantity: N for the force, else dimensionless).

    ``standard_error``: of ``mean``, None when the data give no uncertainty (a bare value, a single
    replicate). ``field``: where the target is in the plan (``targets[2]`` or ``target``).
    """

    name: str
    response: str
    quantity: str
    surface: str
    measurement_model: str
    kind: str  # "replicates" | "range" | "value"
    mean: float
    standard_error: float | None
    replicates: tuple[float, ...] | None = None
    range: tuple[float, float] | None = None
    tolerance_pct: float = 1.0
    weight: float = 1.0
    importance: int = 3
    settings: dict[str, Any] = field(default_factory=dict)
    field: str = "target"
    source: str = "plan"

    @property
    def unit(self) -> str:
        return "N" if self.quantity == "peak_impact_force" else "-"

    @property
    def eval_key(self) -> str:
        """Targets with equal keys read the same simulation (e.g. two drop forces under one model)."""
        return json.dumps([self.response, self.surface, self.measurement_model, self.settings],
                          sort_keys=True)

    def band(self) -> tuple[float, float, float]:
        """The DOE route's goal: (low, target, high): a range's ends around its mid, else the mean +-
        ``tolerance_pct`` of it."""
        if self.range is not None and self.range[1] > self.range[0]:
            return (self.range[0], self.mean, self.range[1])
        tol = abs(self.mean) * self.tolerance_pct / 100.0
        return (self.mean - tol, self.mean, self.mean + tol)

    def measured(self) -> dict[str, Any]:
        """The measurement for reports: ``value`` (the mean) or ``range``, its standard error, its data."""
        out: dict[str, Any] = {"kind": self.kind, "unit": self.unit, "standard_error": self.standard_error}
        if self.range is not None:
            out["range"] = list(self.range)
            out["value"] = self.mean
        else:
            out["value"] = self.mean
        if self.replicates is not None:
            out["replicates"] = list(self.replicates)
        out["source"] = self.source
        return out


def _measurement_problems(err: ValidationError, where: str) -> list[tuple[str, str]]:
    out = []
    for item in err.errors(include_url=False):
        msg = item["msg"].removeprefix("Value error, ")
        sub = ".".join(str(p) for p in item["loc"])
        if msg.startswith("@"):
            sub, _, msg = msg[1:].partition(": ")
        sub = sub.split(".")[0] or "value"
        out.append((f"{where}.{sub}", msg))
    return out


def resolve_targets(plan, card) -> list[ResolvedTarget]:
    """The plan's targets against the base card ``card`` (see the module docstring); PlanError if any
    target is unusable."""
    from materials.card import MEASUREMENT_MODELS, Measurement
    from workbench.calibration.plan import PlanError
    from workbench.calibration.responses import QUANTITIES

    problems: list[tuple[str, str]] = []
    out: list[ResolvedTarget] = []
    single = not plan.targets
    for i, spec in enumerate(plan.target_specs):
        where = "target" if single else f"targets[{i}]"
        quantity = QUANTITIES.get(spec.response)
        if quantity is None:
            problems.append((f"{where}.response", f"{spec.response!r} is not a response"))
            continue
        data: dict[str, Any] = {"replicates": spec.replicates, "range": spec.range, "value": spec.value,
                                "standard_uncertainty": spec.standard_uncertainty}
        surface, model, source = spec.surface, spec.measurement_model, "plan"
        if single:
            t = card.target
            if spec.value is None:
                if t is None:
                    problems.append(("target.value_N", f"card {card.ref} has no target; give the value in N"))
                    continue
                data = {"replicates": None, "range": None, "value": t.value, "standard_uncertainty": None}
                if len(t.replicates) >= 2:  # the card's value is the replicates' mean
                    data = {**data, "value": None, "replicates": t.replicates}
                source = f"card {card.ref} target"
            if model is None:
                if t is None:
                    problems.append(("target.measurement_model", f"card {card.ref} has no target; name one"))
                    continue
                model = t.measurement_model
            surface = t.plate if t is not None else "q235-steel"
        elif spec.measurement is not None:
            m = card.measurement_named(spec.measurement)
            if m is None:
                names = ", ".join(x.name for x in card.measurements) or "none"
                problems.append((f"{where}.measurement", f"card {card.ref} has no measurement "
                                 f"{spec.measurement!r}; it has: {names}"))
                continue
            if m.quantity != quantity:
                problems.append((f"{where}.measurement", f"measurement {m.name!r} is a {m.quantity}; "
                                 f"response {spec.response!r} is compared with a {quantity}"))
                continue
            if surface is not None and surface != m.surface:
                problems.append((f"{where}.surface", f"{surface!r} differs from measurement {m.name!r}'s "
                                 f"surface {m.surface!r}; leave surface out"))
                continue
            data = {"replicates": m.replicates, "range": m.range, "value": m.value,
                    "standard_uncertainty": m.standard_uncertainty}
            surface, model = m.surface, model or m.measurement_model
            source = f"card {card.ref} measurement {m.name}"
        else:
            if surface is None:
                if spec.response != "drop_force":
                    problems.append((f"{where}.surface", "give the card name of the partner material, e.g. "
                                     "'q235-steel' (or take the data with measurement = NAME)"))
                    continue
                surface = card.target.plate if card.target is not None else "q235-steel"
            if model is None:
                problems.append((f"{where}.measurement_model", "give how the simulated value is read: "
                                 + ", ".join(MEASUREMENT_MODELS[quantity])))
                continue
        if model not in MEASUREMENT_MODELS[quantity]:
            problems.append((f"{where}.measurement_model", f"{model!r} does not read a {quantity}; allowed: "
                             + ", ".join(MEASUREMENT_MODELS[quantity])))
            continue
        try:
            m = Measurement(name=spec.name.replace("_", "-").lower(), quantity=quantity, surface=surface,
                            measurement_model=model, **data)
        except ValidationError as err:
            problems += _measurement_problems(err, where)
            continue
        kind = ("replicates" if m.replicates is not None else "range" if m.range is not None else "value")
        out.append(ResolvedTarget(
            name=spec.name, response=spec.response, quantity=quantity, surface=surface,
            measurement_model=model, kind=kind, mean=float(m.mean), standard_error=m.standard_error,
            replicates=None if m.replicates is None else tuple(m.replicates),
            range=None if m.range is None else tuple(m.range), tolerance_pct=spec.tolerance_pct,
            weight=spec.weight, importance=spec.importance, settings=dict(spec.settings), field=where,
            source=source))
    if problems:
        raise PlanError(problems)
    return out
