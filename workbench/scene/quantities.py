"""Annotated field types for physical quantities: each checks its range and names its unit in the error."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import AfterValidator, BeforeValidator, Field


def _number(value: Any) -> Any:
    """Accept ints and floats only (no strings such as "1 mm", no booleans)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"must be a finite number, got {value!r}")
    return float(value)


def _fmt(value: float) -> str:
    return f"{value:g}"


def _optional(fn):
    """Let None through (the field's "absent" value)."""

    def wrapped(value: Any) -> Any:
        return None if value is None else fn(value)

    return wrapped


def _range(low: float | None, high: float | None, unit: str, low_open: bool, high_open: bool):
    unit_text = f" {unit}" if unit else ""

    def check(value: float) -> float:
        ok = True
        if low is not None:
            ok &= value > low if low_open else value >= low
        if high is not None:
            ok &= value < high if high_open else value <= high
        if ok:
            return value
        if high is None:
            rule = f"must be {'>' if low_open else '>='} {_fmt(low)}{unit_text}"
        elif low is None:
            rule = f"must be {'<' if high_open else '<='} {_fmt(high)}{unit_text}"
        else:
            left, right = "(" if low_open else "[", ")" if high_open else "]"
            rule = f"must be in {left}{_fmt(low)}, {_fmt(high)}{right}{unit_text}"
        raise ValueError(f"{rule}, got {_fmt(value)}")

    return check


def quantity(
    description: str,
    unit: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    default: Any = ...,
) -> Any:
    """A float field in `unit` with a range; the unit is written into the field description.
    With `default=None` the field is optional (None means "absent")."""
    low = gt if gt is not None else ge
    high = lt if lt is not None else le
    check = _range(low, high, unit, gt is not None, lt is not None)
    desc = f"{description} [{unit}]" if unit else f"{description} [dimensionless]"
    if default is None:
        return Annotated[
            float | None,
            BeforeValidator(_optional(_number)),
            AfterValidator(_optional(check)),
            Field(default=None, description=desc),
        ]
    return Annotated[
        float, BeforeValidator(_number), AfterValidator(check), Field(default=default, description=desc)
    ]


def _vec3(value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ValueError(f"must be a list of 3 numbers [x, y, z], got {value!r}")
    return tuple(_number(v) for v in value)  # type: ignore[return-value]


def vector(description: str, unit: str, default: Any = ...) -> Any:
    """A 3-vector [x, y, z] in `unit` (world frame); optional when `default=None`."""
    if default is None:
        return Annotated[
            tuple[float, float, float] | None,
            BeforeValidator(_optional(_vec3)),
            Field(default=None, description=f"{description} [{unit}], [x, y, z] in the world frame"),
        ]
    return Annotated[
        tuple[float, float, float],
        BeforeValidator(_vec3),
        Field(default=default, description=f"{description} [{unit}], [x, y, z] in the world frame"),
    ]


def _nonzero(value: tuple[float, float, float]) -> tuple[float, float, float]:
    if math.hypot(*value) == 0.0:
        raise ValueError("must not be the zero vector")
    if not math.isfinite(sum(v * v for v in value)):  # normalised as v / sqrt(v . v) where it is used
        raise ValueError(f"components too large to normalise (their squares overflow), got {list(value)}")
    return value


def direction(description: str, default: Any = ...) -> Any:
    """A non-zero direction [x, y, z] (normalised where it is used)."""
    return Annotated[
        tuple[float, float, float],
        BeforeValidator(_vec3),
        AfterValidator(_nonzero),
        Field(default=default, description=f"{description} [dimensionless direction, any non-zero length]"),
    ]
