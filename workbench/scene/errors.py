"""`SpecError` and the translation of pydantic's errors into `field.path: what is wrong` lines."""

from __future__ import annotations

import re
import types
import typing
from typing import Any

from pydantic import BaseModel, ValidationError


class SpecError(ValueError):
    """A scene spec that cannot be run. `problems` holds one line per problem, each naming the field path
    (`spheres[3].radius: must be > 0 m, got -0.001`); `str()` joins them, prefixed by the source file."""

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        head = f"invalid scene spec {source}" if source else "invalid scene spec"
        super().__init__(head + ":\n" + "\n".join("  " + p for p in self.problems))


def format_loc(loc: tuple[Any, ...]) -> str:
    """('spheres', 3, 'radius') -> 'spheres[3].radius'."""
    out = ""
    for item in loc:
        if isinstance(item, int):
            out += f"[{item}]"
        else:
            out += ("." if out else "") + str(item)
    return out


def _strip(annotation: Any) -> Any:
    """Remove Annotated and Optional wrappers."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
            continue
        if origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(args) == 1:
                annotation = args[0]
                continue
        return annotation


def _union_members(annotation: Any) -> list[type[BaseModel]]:
    annotation = _strip(annotation)
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return [m for m in (_strip(a) for a in typing.get_args(annotation)) if isinstance(m, type)]
    return []


def _tag_of(model: type[BaseModel]) -> str | None:
    field = model.model_fields.get("kind")
    if field is None:
        return None
    args = typing.get_args(field.annotation)
    return args[0] if len(args) == 1 and isinstance(args[0], str) else None


def model_at(root: type[BaseModel], loc: tuple[Any, ...]) -> tuple[type[BaseModel] | None, tuple[Any, ...]]:
    """The pydantic model class that sits at `loc` below `root`, and `loc` with discriminator tags removed.

    Pydantic puts the tag of a discriminated union into the location (`walls.0.plane.normal`); users
    wrote `walls[0].normal`, so tags are dropped from what we print."""
    current: Any = root
    clean: list[Any] = []
    for item in loc:
        current = _strip(current)
        members = _union_members(current)
        if members:
            chosen = [m for m in members if _tag_of(m) == item]
            if chosen:
                current = chosen[0]
                continue
            return None, tuple(clean) + tuple(loc[len(clean) :])
        clean.append(item)
        origin = typing.get_origin(current)
        if isinstance(current, type) and issubclass(current, BaseModel) and isinstance(item, str):
            field = current.model_fields.get(item)
            if field is None:
                return None, tuple(clean)
            current = field.annotation
        elif origin in (list, tuple) and isinstance(item, int):
            args = typing.get_args(current)
            current = args[0] if args else Any
        elif origin is dict and isinstance(item, str):
            current = typing.get_args(current)[1]
        else:
            current = Any
    current = _strip(current)
    if isinstance(current, type) and issubclass(current, BaseModel):
        return current, tuple(clean)
    return None, tuple(clean)


_FIELD_PREFIX = re.compile(r"^([A-Za-z_]\w*)((?:\[\d+\])*(?:\.[\w\[\]]+)*): (.*)$", re.S)


def _join_field(model: type[BaseModel] | None, clean: tuple[Any, ...], message: str) -> str:
    """A validator message that starts with `field: ...` (a field of the model at `clean`, or a full path
    from the root) is joined to the location: `simulation.output_interval: ...`."""
    match = _FIELD_PREFIX.match(message)
    if match and (not clean or (model is not None and match.group(1) in model.model_fields)):
        prefix = format_loc(clean)
        return f"{prefix}.{message}" if prefix else message
    return f"{format_loc(clean) or '(top level)'}: {message}"


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def explain(root: type[BaseModel], exc: ValidationError) -> list[str]:
    """One line per pydantic error, naming the field path as the user wrote it."""
    lines: list[str] = []
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        kind = err["type"]
        if kind == "scene_block":  # spheres / bonds (workbench.scene.arrays): full paths already
            lines.extend(err["ctx"]["problems"].split("\n"))
            continue
        if kind == "extra_forbidden":
            parent, clean_parent = model_at(root, loc[:-1])
            path = format_loc(clean_parent + (loc[-1],))
            allowed = ", ".join(parent.model_fields) if parent is not None else "see `workbench run --help`"
            lines.append(f"{path}: unknown field; allowed here: {allowed}")
            continue
        model, clean = model_at(root, loc)
        path = format_loc(clean) or "(top level)"
        message = err["msg"]
        if kind == "value_error" and message.startswith("Value error, "):
            message = message[len("Value error, ") :]
            for part in message.split("\n  "):
                lines.append(_join_field(model, clean, part))
            continue
        if kind == "missing":
            message = "required field is missing"
        elif kind == "union_tag_invalid":
            ctx = err.get("ctx", {})
            message = f"must be one of {ctx.get('expected_tags')}, got {ctx.get('tag')!r}"
            path = format_loc(clean + (ctx.get("discriminator", "kind").strip("'"),))
        elif kind == "union_tag_not_found":
            message = "required field is missing (it selects the kind of entry)"
            path = format_loc(clean + ("kind",))
        elif kind == "literal_error":
            message = f"must be {err.get('ctx', {}).get('expected')}, got {_short(err.get('input'))}"
        elif "input" in err and kind not in ("model_type", "dict_type"):
            message = f"{message[0].lower()}{message[1:]}, got {_short(err['input'])}"
        lines.append(f"{path}: {message}")
    return lines
