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


def _is_model(annotation: Any) -> bool:
    """A pydantic model class (not a generic alias such as list[int], which passes isinstance(.., type))."""
    return (
        isinstance(annotation, type)
        and typing.get_origin(annotation) is None
        and issubclass(annotation, BaseModel)
    )


def _union_members(annotation: Any) -> list[Any]:
    """The members of a union annotation (Optional's None left out), each stripped; [] for a non-union."""
    annotation = _strip(annotation)
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return [_strip(a) for a in typing.get_args(annotation) if a is not type(None)]
    return []


def _tag_of(model: Any) -> str | None:
    """The discriminator tag (the `kind` literal) of a model in a discriminated union, else None."""
    if not _is_model(model):
        return None
    field = model.model_fields.get("kind")
    if field is None:
        return None
    args = typing.get_args(field.annotation)
    return args[0] if len(args) == 1 and isinstance(args[0], str) else None


def _branch(members: list[Any], item: str) -> Any:
    """The union member that pydantic's location item `item` names: a discriminator tag
    (`translation`), a smart-union label (`list[...]`, `tagged-union[...]`, a model's class name);
    Any when none matches."""
    for m in members:
        if _tag_of(m) == item or (_is_model(m) and m.__name__ == item):
            return m
    for prefix, pick in (
        ("list[", lambda m: typing.get_origin(m) is list),
        ("tuple[", lambda m: typing.get_origin(m) is tuple),
        ("dict[", lambda m: typing.get_origin(m) is dict),
        ("tagged-union[", lambda m: bool(_union_members(m))),
    ):
        if item.startswith(prefix):
            chosen = [m for m in members if pick(m)]
            if len(chosen) == 1:
                return chosen[0]
    return Any


def walk(
    root: type[BaseModel], loc: tuple[Any, ...]
) -> tuple[type[BaseModel] | None, tuple[Any, ...], tuple[tuple[int, str], ...]]:
    """`model_at` plus the union branches the location went through: ((position in the clean location,
    branch label), ...)."""
    current: Any = root
    clean: list[Any] = []
    branches: list[tuple[int, str]] = []
    for item in loc:
        current = _strip(current)
        members = _union_members(current)
        if members and isinstance(item, str):
            # a union's location items are tags or branch labels, never field names: not printed
            current = _branch(members, item)
            branches.append((len(clean), item))
            continue
        clean.append(item)
        origin = typing.get_origin(current)
        if _is_model(current) and isinstance(item, str):
            field = current.model_fields.get(item)
            if field is None:
                return None, tuple(clean), tuple(branches)
            current = field.annotation
        elif origin in (list, tuple) and isinstance(item, int):
            args = [a for a in typing.get_args(current) if a is not Ellipsis]
            if origin is tuple and len(args) > 1:
                current = args[item] if 0 <= item < len(args) else Any
            else:
                current = args[0] if args else Any
        elif origin is dict and isinstance(item, str):
            args = typing.get_args(current)
            current = args[1] if len(args) == 2 else Any
        else:
            current = Any
    current = _strip(current)
    return (current if _is_model(current) else None), tuple(clean), tuple(branches)


def model_at(root: type[BaseModel], loc: tuple[Any, ...]) -> tuple[type[BaseModel] | None, tuple[Any, ...]]:
    """The pydantic model class that sits at `loc` below `root`, and `loc` with discriminator tags and
    union branch labels removed.

    Pydantic puts the tag of a discriminated union into the location (`walls.0.plane.normal`), and the
    branch of a plain union too (`walls.1.mesh.motion.list[...].0.rotation.axis`); users wrote
    `walls[0].normal` and `walls[1].motion[0].axis`, so those are dropped from what we print."""
    model, clean, _ = walk(root, loc)
    return model, clean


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


#: error types meaning "the input is not of this union branch's kind at all"
_MISMATCH = {
    "list_type",
    "tuple_type",
    "dict_type",
    "model_type",
    "model_attributes_type",
    "float_type",
    "int_type",
    "string_type",
    "bool_type",
    "none_required",
    "is_instance_of",
}


def _line(root: type[BaseModel], err: dict[str, Any]) -> list[str]:
    """The printed lines of one pydantic error."""
    loc = tuple(err["loc"])
    kind = err["type"]
    if kind == "scene_block":  # spheres / bonds (workbench.scene.arrays): full paths already
        return err["ctx"]["problems"].split("\n")
    if kind == "extra_forbidden":
        parent, clean_parent = model_at(root, loc[:-1])
        path = format_loc(clean_parent + (loc[-1],))
        allowed = ", ".join(parent.model_fields) if parent is not None else "see `workbench run --help`"
        return [f"{path}: unknown field; allowed here: {allowed}"]
    model, clean = model_at(root, loc)
    path = format_loc(clean) or "(top level)"
    message = err["msg"]
    if kind == "value_error" and message.startswith("Value error, "):
        message = message[len("Value error, ") :]
        return [_join_field(model, clean, part) for part in message.split("\n  ")]
    if kind == "missing":
        message = "required field is missing"
    elif kind == "union_tag_invalid":
        ctx = err.get("ctx", {})
        message = f"must be one of {ctx.get('expected_tags')}, got {ctx.get('tag')!r}"
        path = format_loc(clean + (str(ctx.get("discriminator", "kind")).strip("'"),))
    elif kind == "union_tag_not_found":
        message = "required field is missing (it selects the kind of entry)"
        path = format_loc(clean + ("kind",))
    elif kind == "literal_error":
        message = f"must be {err.get('ctx', {}).get('expected')}, got {_short(err.get('input'))}"
    elif "input" in err and kind not in ("model_type", "dict_type"):
        message = f"{message[0].lower()}{message[1:]}, got {_short(err['input'])}"
    return [f"{path}: {message}"]


def explain(root: type[BaseModel], exc: ValidationError) -> list[str]:
    """One line per pydantic error, naming the field path as the user wrote it.

    Where a field is a plain union (a mesh wall's `motion`: one motion or a list), pydantic reports every
    branch; the branches that the input is not even of the type of are left out when another branch
    says what is wrong inside, and merged into one line when no branch fits."""
    records = []
    for err in exc.errors(include_url=False):
        _, clean, branches = walk(root, tuple(err["loc"]))
        keys = {clean[:pos]: label for pos, label in branches}
        last = clean[: branches[-1][0]] if branches else None
        mismatch = last if last is not None and len(clean) == len(last) and err["type"] in _MISMATCH else None
        records.append({"err": err, "lines": _line(root, err), "branches": keys, "mismatch": mismatch})
    for key in sorted({k for r in records for k in r["branches"]}, key=len):
        group = [r for r in records if key in r["branches"]]
        if not group:
            continue
        fitting = {r["branches"][key] for r in group if r["mismatch"] != key}
        if fitting:
            drop = [r for r in group if r["branches"][key] not in fitting]
        else:
            msgs = (r["err"]["msg"][0].lower() + r["err"]["msg"][1:] for r in group)
            wants = " or ".join(dict.fromkeys(msgs))
            path = format_loc(key) or "(top level)"
            group[0]["lines"] = [f"{path}: {wants}; got {_short(group[0]['err'].get('input'))}"]
            drop = group[1:]
        records = [r for r in records if not any(r is d for d in drop)]
    return [line for r in records for line in r["lines"]]
