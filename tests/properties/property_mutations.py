"""Hypothesis strategies that change one value of a valid input (a decoded TOML/JSON document): a wrong type
or sign, NaN or an infinity, a huge number, a vector one component short or long, a missing or an unknown
key. Each draw is a `Mutation`: the changed document, the path of what changed and how."""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass
from typing import Any

from hypothesis import HealthCheck
from hypothesis import strategies as st

#: the settings of every property test: reproducible (derandomized, no example database), no deadline
#: (a CLI run's first call imports and compiles); each test sets its max_examples
SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

HUGE = (1e308, -1e308, 1e30, 1.7976931348623157e308)
WRONG_TYPES = ("", "abc", True, None, [], {}, [1.0, 2.0, 3.0], {"x": 1})
UNKNOWN_KEY = "no_such_field"


@dataclass
class Mutation:
    data: Any
    path: tuple[Any, ...]
    kind: str
    value: Any = None

    @property
    def field(self) -> str:
        return format_path(self.path)

    def __repr__(self) -> str:  # what hypothesis prints for a falsifying example
        return f"Mutation({self.kind} at {self.field or '(top level)'}: {self.value!r})"


def format_path(path: tuple[Any, ...]) -> str:
    """('walls', 1, 'motion', 0, 'kind') -> 'walls[1].motion[0].kind'."""
    out = ""
    for item in path:
        out += f"[{item}]" if isinstance(item, int) else ("." if out else "") + str(item)
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def paths(doc: Any, prefix: tuple[Any, ...] = (), max_list: int = 4) -> list[tuple[Any, ...]]:
    """Every path below `doc` (dict keys and list items; of long lists the first and last `max_list`)."""
    out: list[tuple[Any, ...]] = []
    if isinstance(doc, dict):
        for key, value in doc.items():
            out.append(prefix + (key,))
            out.extend(paths(value, prefix + (key,), max_list))
    elif isinstance(doc, list):
        n = len(doc)
        keep = range(n) if n <= 2 * max_list else [*range(max_list), *range(n - max_list, n)]
        for i in keep:
            out.append(prefix + (i,))
            out.extend(paths(doc[i], prefix + (i,), max_list))
    return out


def get(doc: Any, path: tuple[Any, ...]) -> Any:
    for item in path:
        doc = doc[item]
    return doc


def _numbers_vector(v: Any) -> bool:
    return isinstance(v, list) and 1 <= len(v) <= 4 and all(_is_number(x) for x in v)


def kinds_for(value: Any, parent: Any) -> list[str]:
    """The mutations that apply to `value` (held in `parent`, a dict or a list)."""
    kinds = ["wrong_type"]
    if isinstance(parent, dict):
        kinds.append("missing")
    if isinstance(value, dict):
        kinds.append("unknown_key")
    if _is_number(value):
        kinds += ["negate", "nan", "inf", "huge"]
    if _numbers_vector(value):
        kinds += ["shorter", "longer", "component_nan", "component_huge"]
    return kinds


@st.composite
def mutations(draw, base: Any, skip=lambda path: False) -> Mutation:
    """One value of `base` changed (see the module docstring). `skip(path)` leaves paths out."""
    candidates = [p for p in paths(base) if not skip(p)]
    path = draw(st.sampled_from(candidates))
    data = copy.deepcopy(base)
    parent = get(data, path[:-1])
    key = path[-1]
    value = parent[key]
    kind = draw(st.sampled_from(kinds_for(value, parent)))
    if kind == "wrong_type":
        new = draw(st.sampled_from([t for t in WRONG_TYPES if type(t) is not type(value)]))
    elif kind == "missing":
        del parent[key]
        return Mutation(data, path, kind)
    elif kind == "unknown_key":
        value[UNKNOWN_KEY] = 1.0
        return Mutation(data, path + (UNKNOWN_KEY,), kind, 1.0)
    elif kind == "negate":
        new = -value if value != 0 else -1.0
    elif kind == "nan":
        new = math.nan
    elif kind == "inf":
        new = draw(st.sampled_from([math.inf, -math.inf]))
    elif kind == "huge":
        new = draw(st.sampled_from(HUGE))
    elif kind == "shorter":
        new = value[:-1]
    elif kind == "longer":
        new = value + [0.0]
    else:
        i = draw(st.integers(0, len(value) - 1))
        new = list(value)
        new[i] = math.nan if kind == "component_nan" else draw(st.sampled_from(HUGE))
        parent[key] = new
        return Mutation(data, path + (i,), kind, new[i])
    parent[key] = new
    return Mutation(data, path, kind, new)


def names_field(message: str, mutation: Mutation, extra: tuple[str, ...] = ()) -> bool:
    """Whether `message` names the changed field: the path down to the changed item (or the entry that
    holds it, at least two levels), or, where a name was removed or changed that other fields refer to,
    the name itself. `extra`: further accepted spellings (e.g. a command-line option)."""
    path = mutation.path
    spellings = set(extra)
    for depth in range(min(2, len(path)), len(path) + 1):
        spellings.add(format_path(path[:depth]))
        spellings.add(".".join(str(x) for x in path[:depth]))  # pydantic's own spelling: parts.0.card
    if len(path) == 1:
        spellings.add(str(path[0]))
    if isinstance(path[-1], str):  # a removed or renamed key that other fields refer to, quoted
        spellings.add(repr(path[-1]))
        # the entry that holds the field, and the field's name in the message (`conditions: give
        # drop_height_mm or ...`)
        holder = format_path(path[:-1])
        if holder and holder in message and re.search(rf"\b{re.escape(path[-1])}\b", message):
            return True
    return any(s and s in message for s in spellings)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        items = [f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items() if x is not None]
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"no TOML for {v!r}")


def to_toml(doc: dict) -> str:
    """A TOML document of `doc` (tables, arrays of tables, inline tables below them). TOML has no null: a
    None value is left out, as if the key were missing."""
    lines: list[str] = []
    tables = []
    for key, value in doc.items():
        if value is None:
            continue
        if isinstance(value, dict):
            tables.append((key, value, False))
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            tables.append((key, value, True))
        else:
            lines.append(f"{json.dumps(str(key))} = {_toml_value(value)}")
    for key, value, array in tables:
        for item in value if array else [value]:
            lines.append(f"\n[[{json.dumps(str(key))}]]" if array else f"\n[{json.dumps(str(key))}]")
            lines.extend(
                f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in item.items() if x is not None
            )
    return "\n".join(lines) + "\n"
