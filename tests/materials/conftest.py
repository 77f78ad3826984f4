import copy
import json
from importlib.resources import files

import pytest

from materials import Library


def builtin_dict(name: str, version: str = "1.0.0") -> dict:
    """A fresh copy of a shipped card's JSON, without its content hash."""
    data = json.loads((files("materials") / "builtin" / f"{name}@{version}.json").read_text(encoding="utf-8"))
    data.pop("content_hash")
    return copy.deepcopy(data)


@pytest.fixture
def pot_dict() -> dict:
    return builtin_dict("sunflower-pot-50")


@pytest.fixture
def pot2_dict() -> dict:
    """sunflower-pot-50@2.0.0: the paper's values with the gapped particle model."""
    return builtin_dict("sunflower-pot-50", "2.0.0")


@pytest.fixture
def steel_dict() -> dict:
    return builtin_dict("q235-steel")


@pytest.fixture
def lib(tmp_path) -> Library:
    return Library(tmp_path / "lib")
