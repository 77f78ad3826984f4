"""What a card records about where it came from: provenance, calibration evidence, derivation.

Calibration evidence is deliberately open: the calibration runner writes JSON-able dicts, and only
a few keys are required (see `CalibrationEvidence`). Numpy scalars and arrays are converted to
plain numbers and lists; non-finite numbers are refused (JSON cannot hold them).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from materials.versions import NAME_PATTERN, VERSION_PATTERN

MeasurementModel = Literal["tekscan", "tekscan_frame_average", "instantaneous", "sampled"]
DATE_PATTERN = r"^\d{4}(-\d{2}(-\d{2})?)?$"


def to_jsonable(obj: Any, path: str = "") -> Any:
    """A copy of `obj` made of dict/list/str/int/float/bool/None only (numpy converted)."""
    if hasattr(obj, "tolist") and not isinstance(obj, str | bytes):
        obj = obj.tolist()
    if isinstance(obj, dict):
        out = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise ValueError(f"@{path or '.'}: key {key!r} is not a string (JSON keys are strings)")
            out[key] = to_jsonable(value, f"{path}.{key}" if path else key)
        return out
    if isinstance(obj, list | tuple):
        return [to_jsonable(v, f"{path}.{i}" if path else str(i)) for i, v in enumerate(obj)]
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"@{path}: {obj} is not a finite number (JSON cannot hold NaN or infinity)")
    if obj is None or isinstance(obj, str | int | float | bool):
        return obj
    raise ValueError(f"@{path}: {type(obj).__name__} is not JSON-able (use numbers, strings, lists, dicts)")


class Citation(BaseModel):
    """A published source of a card's values."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    title: str = Field(min_length=1)
    authors: str | None = None
    publisher: str | None = None
    year: int | None = Field(default=None, ge=1800, le=2200)
    doi: str | None = Field(
        default=None, pattern=r"^10\.\d{4,9}/\S+$", description="only a DOI the source prints"
    )
    url: str | None = None
    licence: str | None = None
    note: str = ""


class Provenance(BaseModel):
    """Where the card as a whole came from."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    citation: Citation | None = None
    test_conditions: str = Field(default="", description="conditions of the tests behind the measured values")
    date: str | None = Field(
        default=None, pattern=DATE_PATTERN, description="when the values were produced, ISO"
    )
    produced_by: str = Field(min_length=1, description="who or what produced the card (person, program, run)")
    notes: str = ""


class Change(BaseModel):
    """One parameter changed from the parent version to this one (values in the path's SI unit)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    path: str
    old: float
    new: float


class Derivation(BaseModel):
    """The parent version a card was derived from and what changed."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    parent_name: str = Field(pattern=NAME_PATTERN)
    parent_version: str = Field(pattern=VERSION_PATTERN)
    parent_hash: str = Field(
        pattern=r"^[0-9a-f]{64}$", description="content hash (sha256) of the parent card"
    )
    changes: tuple[Change, ...] = ()
    note: str = Field(min_length=1, description="why the new version was made")
    date: str | None = Field(default=None, pattern=DATE_PATTERN)


class Factor(BaseModel):
    """A calibrated factor: a card parameter path and the range it was varied over (path's SI unit)."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)

    path: str
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> Factor:
        if self.low > self.high:
            raise ValueError(f"@low: {self.low} is above high {self.high}")
        return self


class Design(BaseModel):
    """The experimental design; `kind` is required (e.g. 'plackett_burman', 'box_behnken'), the rest free."""

    model_config = ConfigDict(extra="allow", frozen=True)

    kind: str = Field(min_length=1)


class VerificationRun(BaseModel):
    """One verification simulation at the final values: its impact force, N (other keys free)."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)

    force: float = Field(gt=0, description="peak impact force of the run under the measurement model, N")


class CalibrationEvidence(BaseModel):
    """Evidence of the calibration a card came out of.

    Required: `factors` (each with `path`, `low`, `high`), `design.kind`, `measurement_model` and
    `target` (N). Everything else is optional; `responses`, `fitted_model` and `extra` hold any
    JSON-able data the calibration runner writes.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    method: str = Field(default="", description="the procedure in words")
    factors: tuple[Factor, ...] = Field(min_length=1)
    design: Design
    responses: tuple[dict[str, Any], ...] = Field(default=(), description="one JSON-able dict per design run")
    fitted_model: dict[str, Any] | None = None
    measurement_model: MeasurementModel
    target: float = Field(gt=0, description="target impact force, N")
    verification_runs: tuple[VerificationRun, ...] = ()
    produced_by: str = ""
    notes: str = ""
    extra: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _plain(cls, data: Any) -> Any:
        if isinstance(data, dict):
            return to_jsonable(data)
        return data

    @field_validator("factors")
    @classmethod
    def _distinct(cls, factors: tuple[Factor, ...]) -> tuple[Factor, ...]:
        paths = [f.path for f in factors]
        if len(set(paths)) != len(paths):
            raise ValueError(f"a factor path is repeated: {paths}")
        return factors
