"""Read a scene spec from a TOML or JSON file (or a dict) into a validated `SceneSpec`."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from pydantic_core import from_json

from workbench.scene.errors import SpecError, explain
from workbench.scene.spec import SceneSpec


def parse_spec(data: Any, base_dir: str | Path | None = None, source: str | None = None) -> SceneSpec:
    """Validate a decoded spec (a dict as TOML/JSON give it). Relative file paths in it are taken
    relative to `base_dir` (default: the current folder). Raises `SpecError` listing every problem."""
    if not isinstance(data, dict):
        raise SpecError([f"(top level): must be a table/object, got {type(data).__name__}"], source)
    try:
        return SceneSpec.model_validate(data, context={"base_dir": str(base_dir) if base_dir else None})
    except ValidationError as exc:
        raise SpecError(explain(SceneSpec, exc), source) from None


def _json_loads(text: str) -> Any:
    """Decode JSON with pydantic-core's parser (a few times quicker than `json` on specs with thousands of
    entries, floats read identically); anything it refuses goes through `json`, whose errors we report."""
    try:
        return from_json(text)
    except ValueError:
        return json.loads(text)


def load_spec(path: str | Path) -> SceneSpec:
    """Read `path` (`.toml` or `.json`), validate it and return the spec. File paths inside the spec are
    relative to the spec's folder. Raises `SpecError` naming the file, the line where a file cannot be
    decoded, and the field path of every invalid value."""
    path = Path(path)
    source = str(path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise SpecError([f"file name must end in .toml or .json, got {path.name!r}"], source)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError([f"cannot read the file: {exc.strerror or exc}"], source) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(
            [f"not UTF-8 text (byte {exc.start}); is this really a scene spec?"], source
        ) from None
    try:
        data = tomllib.loads(text) if suffix == ".toml" else _json_loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError([f"malformed TOML: {exc}"], source) from None
    except json.JSONDecodeError as exc:
        raise SpecError(
            [f"malformed JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"], source
        ) from None
    return parse_spec(data, base_dir=path.resolve().parent, source=source)
