"""The one headline comparison: the card's calibration model decides which reading meets the target."""

import pytest

from materials import Library
from workbench.drop.report import headline
from workbench.drop.setup import matched_measurement_model


@pytest.fixture(scope="module")
def cards():
    lib = Library()
    return lib.resolve("sunflower-pot-50@1.0.0"), lib.resolve("sunflower-pot-50@2.0.0")


def test_matched_model_is_the_calibration_evidence_else_the_target(cards):
    old, new = cards
    assert matched_measurement_model(new) == "sampled"  # the paper matched EDEM's reported force
    assert new.target.measurement_model == "tekscan"  # ... to what the sensor measured
    assert matched_measurement_model(old) == old.calibration.measurement_model == "tekscan"
    bare = new.model_copy(update={"calibration": None})
    assert matched_measurement_model(bare) == "tekscan"  # no evidence: the target's own model
    assert matched_measurement_model(new.model_copy(update={"target": None})) is None


def _summary(model):
    forces = {"instantaneous": 15.0, "sampled": 12.0, "tekscan": 6.0, "tekscan_frame_average": 4.0}
    errors = {k: 100 * (v - 11.78) / 11.78 for k, v in forces.items()}
    return {
        "target_N": 11.78,
        "measurement_model": model,
        "target_measurement_model": "tekscan",
        "peak_force_N": forces,
        "relative_error_pct": errors[model],
        "relative_error_by_model_pct": errors,
    }


def test_headline_names_the_model_next_to_the_number_and_lists_the_others():
    line = headline(_summary("sampled"))
    assert line.startswith("Impact force 12.00 N (sampled, the model the card's calibration matched)")
    assert "against the measured 11.78 N (tekscan): +1.87 %" in line
    others = line.split("Other readings: ")[1]
    assert "instantaneous 15.00 N (+27.3 %)" in others and "tekscan 6.00 N (-49.1 %)" in others
    assert "sampled" not in others
    assert headline({"target_N": None, "measurement_model": None}) == "no target on the card: no comparison"


def test_load_duration_spans_the_outputs_above_a_tenth_of_the_peak():
    from workbench.drop.summary import load_duration

    # a bottom-layer spike, a gap (the layer bounced off), the pot's load, and a loose sphere resting after
    f = [0.0, 15.0, 0.0, 0.0, 3.0, 12.0, 8.0, 1.0, 0.02, 0.02]
    assert load_duration(f, 1e-4) == pytest.approx(5 * 1e-4)  # outputs 1 (15 N) to 6 (8 N >= 1.5 N)
    assert load_duration([0.0, 0.0], 1e-4) is None
