"""Property: no damaged result file ends in a traceback. `read_results` either reads a file and returns its
contents, or raises `ResultsError` naming the file; nothing else escapes. Damage: the file cut at any
offset, bytes overwritten anywhere, and attributes or datasets of another schema (a newer version, an
unfinished run, a spec that is no JSON, a dataset removed, of the wrong shape or type)."""

from __future__ import annotations

import json
import shutil
import tempfile
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from property_mutations import SETTINGS

from workbench.cli.run import run
from workbench.results import ResultsError, read_results

_FOLDER = Path(tempfile.mkdtemp(prefix="workbench-results-property-"))


def _original() -> Path:
    """One small valid result: the two-sphere scene for 2 ms (written once per session)."""
    out = _FOLDER / "two_spheres.h5"
    if not out.exists():
        scenes = Path(__file__).resolve().parents[2] / "workbench" / "examples" / "scenes"
        data = tomllib.loads((scenes / "two_spheres.toml").read_text())
        data["simulation"].update(duration=0.002, output_interval=0.0005, time_step=2.5e-5)
        spec = _FOLDER / "spec.json"
        spec.write_text(json.dumps(data))
        result = CliRunner().invoke(run, [str(spec), "--out", str(out)], catch_exceptions=False)
        assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module", autouse=True)
def _cleanup():
    yield
    shutil.rmtree(_FOLDER, ignore_errors=True)


def _read(path: Path) -> None:
    try:
        res = read_results(path)
    except ResultsError as exc:
        assert str(path) in str(exc) and exc.problem
        return
    assert len(res.time) >= 1 and np.all(np.isfinite(res.time))


def test_the_original_reads():
    res = read_results(_original())
    assert len(res.time) == 5 and res.particle_position.shape == (5, 2, 3)


@settings(max_examples=30, **SETTINGS)
@given(st.floats(0.0, 1.0, exclude_max=True))
def test_truncated_anywhere(fraction):
    original = _original()
    data = original.read_bytes()
    cut = _FOLDER / "cut.h5"
    cut.write_bytes(data[: int(fraction * len(data))])
    with pytest.raises(ResultsError, match="cut.h5"):
        read_results(cut)


@settings(max_examples=40, **SETTINGS)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(0, 255)),
        min_size=1,
        max_size=8,
    )
)
def test_bytes_overwritten(changes):
    data = bytearray(_original().read_bytes())
    for where, byte in changes:
        data[int(where * len(data))] = byte
    damaged = _FOLDER / "flipped.h5"
    damaged.write_bytes(bytes(data))
    _read(damaged)


def _attr(name, value):
    def change(f):
        f.attrs[name] = value

    return change


def _delete(name):
    def change(f):
        if name in f.attrs:
            del f.attrs[name]
        else:
            del f[name]

    return change


def _replace(name, value):
    def change(f):
        del f[name]
        f[name] = value

    return change


SCHEMA_CHANGES = {
    "newer schema_version": _attr("schema_version", 99),
    "schema_version a string": _attr("schema_version", "two"),
    "schema_version 0": _attr("schema_version", 0),
    "unfinished": _attr("complete", False),
    "spec no JSON": _attr("spec", "{not json"),
    "cards no JSON": _attr("cards", "[1, 2"),
    "time_step a string": _attr("time_step", "fast"),
    "no spec": _delete("spec"),
    "no schema_version": _delete("schema_version"),
    "no time": _delete("time"),
    "no positions": _delete("particles/position"),
    "no walls": _delete("walls"),
    "time of another length": _replace("time", np.zeros(3)),
    "time as text": _replace("time", np.array([b"a", b"b", b"c", b"d", b"e"])),
    "positions 2-D": _replace("particles/position", np.zeros((5, 6))),
    "radius of another length": _replace("particles/radius", np.ones(7)),
    "bond pairs 3 wide": _replace("bonds/pairs", np.zeros((1, 3), np.int64)),
    "wall force 1-D": _replace("walls/plate/force", np.zeros(5)),
    "no step": _delete("step"),
}


@pytest.mark.parametrize("change", sorted(SCHEMA_CHANGES))
def test_another_schema(change):
    damaged = _FOLDER / "schema.h5"
    shutil.copyfile(_original(), damaged)
    with h5py.File(damaged, "r+") as f:
        SCHEMA_CHANGES[change](f)
    with pytest.raises(ResultsError, match="schema.h5"):
        read_results(damaged)
