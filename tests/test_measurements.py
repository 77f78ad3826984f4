"""workbench.measurements.compare: a simulated value against the card's measurement."""

import json
import math
import statistics
import sys
from pathlib import Path

import pytest

# pytest puts tests/ first on sys.path for a module at the top of tests/, where the folder
# tests/materials/ (no __init__) would be imported as the namespace package `materials`, ahead of the
# editable install's finder: put the repository root first so the real package wins
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from materials import Library, MaterialCard  # noqa: E402
from workbench.measurements import compare  # noqa: E402

POT = "sunflower-pot-50"


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return Library(tmp_path_factory.mktemp("lib"))


@pytest.fixture(scope="module")
def pot3(lib):
    return lib.resolve(f"{POT}@3.0.0")


def test_force_from_replicates(pot3):
    reps = [10.92, 11.96, 11.82, 12.58, 11.62]
    mean, se = statistics.fmean(reps), statistics.stdev(reps) / math.sqrt(5)
    row = compare(pot3, "peak_impact_force", "q235-steel", 12.0, model="tekscan")
    assert row["name"] == "drop_force_steel" and row["unit"] == "N"
    m = row["measured"]
    assert m["replicates"] == reps and m["range"] is None
    assert m["mean"] == pytest.approx(mean) and m["standard_error"] == pytest.approx(se)
    assert m["interval"] == pytest.approx([mean - 2 * se, mean + 2 * se])
    assert row["inside"] is True  # 12.0 lies within 11.78 +- 2 x 0.268
    assert row["relative_error_pct"] == pytest.approx((12.0 - mean) / mean * 100)
    assert row["measurement_model"] == "tekscan" and row["same_model"] is True and "Table 2" in row["source"]
    outside = compare(pot3, "peak_impact_force", "q235-steel", 13.0, model="sampled")
    assert (
        outside["inside"] is False
        and outside["same_model"] is False
        and outside["simulated_model"] == "sampled"
    )
    json.dumps(row)  # JSON-able as it is


def test_range_measurements(pot3):
    row = compare(pot3, "restitution", POT, 0.29)
    assert row["name"] == "restitution_substrate" and row["measured"]["range"] == [0.29, 0.36]
    assert row["inside"] is True and row["measured"]["interval"] == [0.29, 0.36]  # a bound is inside
    assert row["relative_error_pct"] == pytest.approx((0.29 - 0.325) / 0.325 * 100)
    assert row["same_model"] is None and row["simulated_model"] is None
    low = compare(pot3, "static_friction", "q235-steel@1.0.0", 0.7299)
    assert low["name"] == "friction_steel" and low["inside"] is False
    assert low["measured"]["standard_error"] == pytest.approx(0.12 / math.sqrt(12))


def test_named_measurement_and_absent_ones(pot3, lib):
    row = compare(pot3, "peak_impact_force", "q235-steel", 10.56, name="drop_force_steel_stemless")
    assert row["name"] == "drop_force_steel_stemless" and row["inside"] is True
    assert row["relative_error_pct"] == pytest.approx((10.56 - 10.564) / 10.564 * 100)
    assert compare(pot3, "restitution", "hdpe-plastic", 0.3) is None
    assert compare(lib.resolve(f"{POT}@2.0.0"), "restitution", "q235-steel", 0.2) is None  # no measurements


def test_value_without_uncertainty_has_no_interval(pot3):
    data = pot3.to_dict(with_hash=False)
    data["version"] = "9.0.0"
    data["measurements"] = [
        {"name": "e", "quantity": "restitution", "surface": "q235-steel", "value": 0.25,
         "measurement_model": "mass_centre"},
        {"name": "e2", "quantity": "restitution", "surface": POT, "value": 0.3, "standard_uncertainty": 0.01,
         "measurement_model": "mass_centre"},
    ]  # fmt: skip
    card = MaterialCard.from_dict(data)
    row = compare(card, "restitution", "q235-steel", 0.2, model="mass_centre")
    assert (
        row["inside"] is None
        and row["measured"]["interval"] is None
        and row["measured"]["standard_error"] is None
    )
    assert row["relative_error_pct"] == pytest.approx(-20.0)
    row = compare(card, "restitution", POT, 0.321)
    assert row["measured"]["interval"] == pytest.approx([0.28, 0.32]) and row["inside"] is False


@pytest.mark.parametrize(
    "args, kwargs, words",
    [
        (("stiffness", "q235-steel", 1.0), {}, "quantity: 'stiffness'"),
        (("restitution", "q235-steel", float("nan")), {}, "simulated: nan"),
        (("restitution", "q235-steel", "0.2"), {}, "simulated: '0.2'"),
        (("restitution", "q235-steel", 0.2), {"model": "tekscan"}, "model: 'tekscan'"),
        (("restitution", "q235-steel", 0.2), {"name": "nothing"}, "name: .* has no measurement 'nothing'"),
        (("restitution", "q235-steel", 0.2), {"name": "restitution_substrate"}, "on sunflower-pot-50, not"),
    ],
)
def test_bad_arguments_name_the_parameter(pot3, args, kwargs, words):
    with pytest.raises(ValueError, match=words):
        compare(pot3, *args, **kwargs)
