"""`Measurement` on a card: refusals naming the field, derived statistics, lookups, released hashes."""

import json
import math
import statistics

import pytest
from hypothesis import given
from hypothesis import strategies as st

from materials import CardError, MaterialCard, Measurement

POT = "sunflower-pot-50"
# released content hashes (results files record them): the new field must not move them
RELEASED = {
    "1.0.0": "ad9452a9e05c4420c781d25a54c08785a633305404f52ca6f8e04eb5b872d685",
    "2.0.0": "c41a3825302b13e05aa2fe50b38d7780c024b30507148995c69ccee02846230f",
}


def restitution(**over) -> dict:
    m = {
        "name": "restitution_steel",
        "quantity": "restitution",
        "surface": "q235-steel",
        "range": [0.18, 0.27],
        "measurement_model": "camera_marked_point",
    }
    m.update(over)
    return {k: v for k, v in m.items() if v is not None}


def card_with(pot2_dict, *measurements) -> MaterialCard:
    data = dict(pot2_dict, version="9.0.0", measurements=list(measurements))
    return MaterialCard.from_dict(data)


def refused(pot2_dict, *measurements) -> dict[str, str]:
    with pytest.raises(CardError) as exc:
        card_with(pot2_dict, *measurements)
    return dict(exc.value.problems)


@pytest.mark.parametrize(
    "over, path, words",
    [
        ({"range": None}, "value", "at least one of replicates, range or value"),
        ({"range": [0.27, 0.18]}, "range", "low 0.27 is above high 0.18"),
        ({"range": [0.18, 1.2]}, "range.1", "allowed in (0, 1]"),
        ({"range": [0.0, 0.2]}, "range.0", "allowed in (0, 1]"),
        ({"replicates": [0.2, -0.1]}, "replicates.1", "allowed in (0, 1]"),
        ({"replicates": []}, "replicates", "empty"),
        ({"value": 0.3}, "value", "outside range [0.18, 0.27]"),
        ({"value": 0.2, "standard_uncertainty": 0.0}, "standard_uncertainty", "greater than 0"),
        ({"range": None, "value": 0.2, "standard_uncertainty": -0.01}, "standard_uncertainty", ""),
        ({"standard_uncertainty": 0.01}, "standard_uncertainty", "`value`, which is not given"),
        ({"measurement_model": "tekscan"}, "measurement_model", "camera_marked_point, mass_centre"),
        ({"measurement_model": "ruler"}, "measurement_model", "tekscan"),
        ({"quantity": "stiffness"}, "quantity", "restitution"),
        ({"surface": "Steel Plate"}, "surface", "pattern"),
        ({"name": "Bad Name"}, "name", "pattern"),
        ({"drop_height": 0.0}, "drop_height", "greater than 0"),
        ({"colour": "red"}, "colour", "unknown field"),
    ],
)
def test_refusals_name_the_field(pot2_dict, over, path, words):
    problems = refused(pot2_dict, restitution(**over))
    path = f"measurements.0.{path}"
    assert path in problems, problems
    assert words in problems[path]


@pytest.mark.parametrize(
    "quantity, model, bad, path",
    [
        ("static_friction", "inclinometer", {"range": [0.0, 0.5]}, "measurements.0.range.0"),
        ("static_friction", "inclinometer", {"value": -0.2}, "measurements.0.value"),
        ("peak_impact_force", "tekscan", {"replicates": [10.9, 0.0]}, "measurements.0.replicates.1"),
        ("peak_impact_force", "sampled", {"value": -1.0}, "measurements.0.value"),
    ],
)
def test_physical_bounds_per_quantity(pot2_dict, quantity, model, bad, path):
    m = {"name": "m", "quantity": quantity, "surface": "q235-steel", "measurement_model": model, **bad}
    problems = refused(pot2_dict, m)
    assert path in problems and quantity in problems[path]


def test_friction_has_no_drop_height(pot2_dict):
    m = {"name": "f", "quantity": "static_friction", "surface": "q235-steel", "range": [0.7, 0.8]}
    problems = refused(pot2_dict, dict(m, measurement_model="inclinometer", drop_height=0.35))
    assert "no drop height" in problems["measurements.0.drop_height"]


def test_duplicate_names_are_refused_naming_both(pot2_dict):
    a = restitution()
    b = restitution(surface=POT, range=[0.29, 0.36])
    problems = refused(pot2_dict, a, restitution(name="other"), b)
    msg = problems["measurements.2.name"]
    assert "'restitution_steel'" in msg and "measurements.0" in msg


def test_derived_statistics_from_replicates_range_and_value():
    reps = (10.92, 11.96, 11.82, 12.58, 11.62)
    m = Measurement(
        name="f",
        quantity="peak_impact_force",
        surface="q235-steel",
        replicates=reps,
        measurement_model="tekscan",
    )
    se = statistics.stdev(reps) / math.sqrt(len(reps))
    assert m.mean == pytest.approx(statistics.fmean(reps)) and m.standard_error == pytest.approx(se)
    assert m.interval == pytest.approx((m.mean - 2 * se, m.mean + 2 * se)) and m.unit == "N"

    r = Measurement(**restitution())
    assert r.mean == pytest.approx(0.225) and r.interval == (0.18, 0.27) and r.unit == "-"
    # sd of a uniform distribution over [a, b], by integration: sqrt(int (x - mid)^2 dx / (b - a))
    a, b = 0.18, 0.27
    assert r.standard_error == pytest.approx(math.sqrt(((b - a) / 2) ** 3 * 2 / 3 / (b - a)))

    v = Measurement(**restitution(range=None, value=0.3, standard_uncertainty=0.02))
    assert (v.mean, v.standard_error) == (0.3, 0.02) and v.interval == pytest.approx((0.26, 0.34))
    bare = Measurement(**restitution(range=None, value=0.3))
    assert bare.standard_error is None and bare.interval is None
    # value given with a range: the value is the mean, the range the interval
    both = Measurement(**restitution(value=0.2))
    assert both.mean == 0.2 and both.interval == (0.18, 0.27)
    one = Measurement(**restitution(range=None, replicates=[0.25]))
    assert one.mean == 0.25 and one.standard_error is None


@given(st.floats(0.01, 1.0), st.floats(0.0, 1.0))
def test_range_statistics(low, frac):
    high = min(1.0, low + frac * (1.0 - low))
    m = Measurement(**restitution(range=[low, high]))
    assert m.interval == (low, high) and low <= m.mean <= high
    assert m.standard_error == pytest.approx((high - low) / math.sqrt(12.0))


def test_lookup_by_quantity_surface_and_name(pot2_dict):
    force = {"quantity": "peak_impact_force", "surface": "q235-steel", "measurement_model": "tekscan"}
    card = card_with(
        pot2_dict,
        dict(force, name="whole", replicates=[11.0, 12.0]),
        dict(force, name="stemless", replicates=[10.0, 11.0]),
        restitution(surface=POT, range=[0.29, 0.36], name="rest_pot"),
    )
    assert card.measurement("peak_impact_force", "q235-steel").name == "whole"  # the first listed
    assert card.measurement("peak_impact_force", "q235-steel@1.0.0").name == "whole"
    assert card.measurement("restitution", POT).name == "rest_pot"
    assert card.measurement("restitution", "q235-steel") is None
    assert card.measurement("static_friction", POT) is None
    assert card.measurement_named("stemless").replicates == (10.0, 11.0)
    assert card.measurement_named("nothing") is None
    with pytest.raises(CardError, match="'stiffness' is not one of peak_impact_force, restitution"):
        card.measurement("stiffness", POT)


def test_measurements_round_trip_and_show_in_the_hash(pot2_dict):
    card = card_with(pot2_dict, restitution())
    again = MaterialCard.from_json(card.to_json())
    assert again == card and again.content_hash == card.content_hash
    other = card_with(pot2_dict, restitution(range=[0.18, 0.28]))
    assert other.content_hash != card.content_hash
    assert json.loads(card.to_json())["measurements"][0]["range"] == [0.18, 0.27]


def test_released_hashes_unchanged(pot_dict, pot2_dict, lib):
    for version, digest in RELEASED.items():
        card = lib.resolve(f"{POT}@{version}")
        assert card.content_hash == digest and card.measurements == ()
        assert "measurements" not in card.to_dict()
    # an explicitly empty list is the same content as no field
    assert MaterialCard.from_dict(dict(pot2_dict, measurements=[])).content_hash == RELEASED["2.0.0"]
    assert MaterialCard.from_dict(dict(pot_dict, measurements=[])).content_hash == RELEASED["1.0.0"]


def test_missing_surface_card_is_reported(pot2_dict, lib):
    card = card_with(pot2_dict, restitution(surface="glass-plate"), restitution(name="self", surface=POT))
    assert lib.missing_partners(card) == [("measurements.0.surface", "glass-plate")]


def test_schema_lists_the_field():
    from materials.card import card_json_schema

    schema = card_json_schema()
    assert "measurements" in schema["properties"] and "Measurement" in schema["$defs"]
    assert "measurements" not in schema.get("required", [])


def test_derived_card_keeps_measurements(lib):
    card = lib.resolve(f"{POT}@3.0.0")
    child = card.derive({"bond.radius": 1.4e-3}, version="3.1.0", note="test")
    assert child.measurements == card.measurements
