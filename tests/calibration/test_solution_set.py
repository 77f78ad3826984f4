"""The DOE route's solution set: settings the response surface predicts within the target's tolerance.

The closed-form stand-in (tests/calibration/runfns.py) is a known quadratic, so the set can be checked
against the true response, not only against the model that chose it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import runfns

from materials import Library
from workbench.calibration.plan import parse_plan
from workbench.calibration.runner import run_calibration
from workbench.calibration.stages.optimise import MAX_SOLUTION_SAMPLES, solution_set


def _plan(**overrides):
    data = {
        "name": "closed-form",
        "base_card": "sunflower-pot-50@1.0.0",
        "new_version": "1.1.0",
        "note": "solution set against a closed-form response",
        "factors": [{"name": n, "path": p, "low": lo, "high": hi}
                    for n, (p, lo, hi) in runfns.FACTORS.items()],
        "stages": {"screening": {"center_points": 1}, "path": {"steps": 5}, "rsm": {"center_points": 5},
                   "verify": {"runs": 3}},
    }
    data.update(overrides)
    return parse_plan(data)


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("solution-set")
    lib = Library(tmp / "lib")
    summary = run_calibration(_plan(), tmp / "out", library=lib, workers=1, progress=False,
                              simulate=runfns.quadratic, report=False)
    return summary, lib, tmp / "out"


def _true_force(values: dict[str, float], seed: int = 0) -> float:
    """The stand-in's force at these factor values (the others at their range centres), no noise."""
    u = {n: 0.0 for n in runfns.FACTORS}
    for n, v in values.items():
        _, lo, hi = runfns.FACTORS[n]
        u[n] = (v - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
    return runfns.quadratic_force(None, u, seed) - runfns.noise(seed)


def test_solution_set_follows_the_contract(calibrated):
    summary, _, out = calibrated
    sol = summary["stages"]["optimise"]["solution_set"]
    assert sol["model"] == "quadratic_rsm"
    assert sol["factors"] == summary["selected_factors"] == ["X2", "X4", "X9"]
    assert sol["paths"] == {n: [runfns.FACTORS[n][0]] for n in sol["factors"]}
    assert sol["target_N"] == 11.78 and sol["tolerance_pct"] == 1.0
    assert sol["measurement_model"] == "tekscan"
    assert 2 <= len(sol["samples"]) <= MAX_SOLUTION_SAMPLES
    assert sol["sample_count"] >= len(sol["samples"])
    # the level set F = 11.78 +- 1 % crosses the box: a sizeable share of the candidates is on it
    assert sol["sample_count"] > MAX_SOLUTION_SAMPLES
    json.dumps(sol, allow_nan=False)
    # the stage's file holds it too
    saved = json.loads((out / "optimise.json").read_text())
    assert saved["solution_set"] == sol


def test_the_new_card_carries_the_solution_set(calibrated):
    summary, lib, _ = calibrated
    card = lib.resolve(summary["card"]["ref"])
    sol = summary["stages"]["optimise"]["solution_set"]
    assert card.calibration.extra["solution_set"] == sol
    # the set's factors and paths are the card's: setting a sample's values is a valid derivation
    s = sol["samples"][0]
    changes = {p: s["values"][n] for n in sol["factors"] for p in sol["paths"][n]}
    derived = card.derive(changes, version="1.1.1", note="a solution-set sample")
    for n in sol["factors"]:
        assert derived.get(sol["paths"][n][0]) == pytest.approx(s["values"][n], rel=1e-12)


def test_every_sample_is_predicted_within_tolerance_and_the_truth_agrees(calibrated):
    summary, _, _ = calibrated
    sol = summary["stages"]["optimise"]["solution_set"]
    tol = 11.78 * 0.01
    box = summary["stages"]["rsm"]["design"]["ranges"]
    for s in sol["samples"]:
        assert set(s["values"]) == set(sol["factors"])
        assert abs(s["predicted_N"] - 11.78) <= tol
        assert s["predicted_sd_N"] > 0.0
        for n, v in s["values"].items():
            assert box[n][0] <= v <= box[n][1]
        # the model is the closed form up to the 0.02 N packing scatter, so the truth is within the
        # tolerance plus the model's own error (its predicted-mean standard error, 4 of them)
        assert abs(_true_force(s["values"]) - 11.78) <= tol + 4.0 * s["predicted_sd_N"]
    # and the samples differ (a spread set, not one point repeated)
    values = np.array([[s["values"][n] for n in sol["factors"]] for s in sol["samples"]])
    assert np.all(np.ptp(values, axis=0) > 0.0)


def test_predictions_are_those_of_the_fitted_surface(calibrated):
    """The statsmodels predictions agree with the rsm model's own predict (same OLS fit)."""
    summary, _, _ = calibrated
    from workbench.calibration import analysis, designs

    rsm = summary["stages"]["rsm"]
    ranges = {n: tuple(v) for n, v in rsm["design"]["ranges"].items()}
    coded = np.array(rsm["design"]["coded"], float)
    y = np.array([r["response_N"] for r in rsm["runs"]])
    model = analysis.rsm(coded, y, list(ranges), ranges=ranges)
    sol = summary["stages"]["optimise"]["solution_set"]
    for s in sol["samples"][:10]:
        x = designs.to_coded(np.array([s["values"][n] for n in model.names]), ranges)
        pred = model.predict(np.atleast_2d(x), interval=None).iloc[0]
        assert s["predicted_N"] == pytest.approx(pred["predicted"], rel=1e-9)
        assert s["predicted_sd_N"] == pytest.approx(pred["std_error"], rel=1e-6)


def test_the_set_is_deterministic_and_empty_when_the_target_is_off_the_surface(calibrated):
    summary, _, tmp = calibrated
    from workbench.calibration import analysis
    from workbench.calibration.stages.base import Context

    rsm = summary["stages"]["rsm"]
    ranges = {n: tuple(v) for n, v in rsm["design"]["ranges"].items()}
    coded = np.array(rsm["design"]["coded"], float)
    y = np.array([r["response_N"] for r in rsm["runs"]])
    model = analysis.rsm(coded, y, list(ranges), ranges=ranges)

    def ctx(target):
        return Context(_plan(), None, target, "tekscan", 1.0, tmp, simulate=None)

    again = solution_set(ctx(11.78), model)
    assert again == summary["stages"]["optimise"]["solution_set"]
    far = solution_set(ctx(100.0), model)
    assert far["samples"] == [] and far["sample_count"] == 0
