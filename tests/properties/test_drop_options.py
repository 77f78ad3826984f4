"""Property: no `workbench drop` command line made from a valid one by changing one option ends in a
traceback. The command runs in-process (exceptions not caught) with the simulation replaced by the drop's
complete validation (`workbench.drop.resolve`: cards, defaults from the pot card, every range and
cross-check, and the output paths), which `run_drop` does before anything is simulated. A refusal exits 2
and names the option; an accepted command line exits 0 and writes nothing."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from types import SimpleNamespace

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from property_mutations import SETTINGS

from workbench.cli.drop import _OPTION, drop

#: a valid command line (option -> value); flags are left out
BASE = {
    "--card": "sunflower-pot-50@2.0.0",
    "--plate-card": "q235-steel",
    "--height-mm": "350",
    "--tilt-deg": "10",
    "--tilt-axis": "x",
    "--particle-radius-mm": "1.5",
    "--packing": "simple_cubic",
    "--replicates": "2",
    "--seed": "3",
    "--start-gap-mm": "0.5",
    "--after-impact-ms": "10",
    "--output-interval-ms": "0.1",
    "--sampled-interval-ms": "1",
    "--time-step-s": "1e-6",
    "--max-overlap-ratio": "1.0",
    "--device": "cpu",
}
VALUES = ["abc", "", "-1", "0", "nan", "inf", "-inf", "1e308", "1e30", "-1e308", "2.5", "@", "x@y"]


@pytest.fixture(autouse=True)
def _validate_only(monkeypatch):
    """`run_drop` replaced by its checks: `resolve` and the output paths; no simulation."""
    import workbench.drop as drop_pkg
    from workbench.drop.setup import check_output_path, resolve

    def validate_only(cfg, out=None, rrd=None, progress=None, library=None, **_):
        resolve(cfg, library)
        check_output_path(out, "out", (".h5", ".hdf5"))
        check_output_path(rrd, "rrd", (".rrd",))
        return SimpleNamespace(summary={"validated": True}, out=[], rrd=[])

    monkeypatch.setattr(drop_pkg, "run_drop", validate_only)


@st.composite
def command_lines(draw):
    options = dict(BASE)
    option = draw(st.sampled_from([*BASE, "--out", "--rrd", "--no-such-option"]))
    kind = draw(st.sampled_from(["value", "missing_value", "removed"]))
    if option in ("--out", "--rrd", "--no-such-option"):
        kind = "value"
    if kind == "removed":
        del options[option]
    elif kind == "value":
        options[option] = draw(st.sampled_from(VALUES + ["result.txt", "no/such/folder/r.h5"]))
    if kind == "missing_value":  # the option last, without its value
        del options[option]
        return option, kind, [x for pair in options.items() for x in pair] + [option]
    return option, kind, [x for pair in options.items() for x in pair]


def _named(option: str, output: str) -> bool:
    field = {v: k for k, v in _OPTION.items()}.get(option, "")
    return option in output or (field and f"{field}:" in output)


def test_the_base_command_line_is_accepted():
    with tempfile.TemporaryDirectory() as tmp:
        args = [x for pair in BASE.items() for x in pair] + ["--library", str(Path(tmp) / "lib"), "--json"]
        result = CliRunner().invoke(drop, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == {"validated": True}


@settings(max_examples=60, **SETTINGS)
@given(command_lines())
def test_one_option_changed(case):
    option, kind, args = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        args = [str(folder / a) if a.endswith((".h5", ".txt")) else a for a in args]
        result = CliRunner().invoke(
            drop, ["--library", str(folder / "lib"), "--json", *args], catch_exceptions=False
        )
        assert result.exit_code in (0, 2), result.output
        if result.exit_code == 2:
            assert _named(option, result.output), f"{option} ({kind}): not named in\n{result.output}"
        else:
            assert json.loads(result.output[result.output.index("{") :]) == {"validated": True}
        assert sorted(p.name for p in folder.iterdir()) in ([], ["lib"])
