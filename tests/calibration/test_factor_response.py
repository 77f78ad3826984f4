"""The analysis of benchmarks/paper_factor_response.py on the paper's shipped tables."""

from __future__ import annotations

import importlib.util
import statistics
from pathlib import Path

import numpy as np
import pytest

from workbench.calibration import designs
from workbench.calibration.plan import example_path, load_plan

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "paper_factor_response.py"
_spec = importlib.util.spec_from_file_location("paper_factor_response", _PATH)
pfr = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pfr)

NAMES = [f"X{i}" for i in range(1, 10)]
#: EDEM's main effects over Table 4 as the issue that asked for the benchmark reports them, N
ISSUE_EDEM_EFFECTS = [1.08, 1.19, 1.13, -1.99, 2.67, 0.43, 1.29, 0.28, 2.97]


@pytest.fixture(scope="module")
def tables():
    return {n: pfr.read_table(n) for n in ("table4_plackett_burman", "table6_steepest_ascent",
                                           "table8_box_behnken")}


@pytest.fixture(scope="module")
def plan():
    return load_plan(example_path("paper"))


def test_edem_main_effects_over_table4_are_the_issues(tables):
    t4 = tables["table4_plackett_burman"]
    fx = pfr.main_effects(t4[NAMES].to_numpy(float), t4["impact_force_N"], NAMES)
    assert list(fx) == NAMES
    for name, expected in zip(NAMES, ISSUE_EDEM_EFFECTS, strict=True):
        assert fx[name] == pytest.approx(expected, abs=0.01), name


def test_main_effects_of_a_linear_response_on_an_orthogonal_design_are_twice_the_slopes():
    coded = designs.plackett_burman(9)
    b = np.linspace(-2.0, 3.0, 9)
    y = 7.0 + coded @ b
    fx = pfr.main_effects(coded, y, NAMES)
    assert [fx[n] for n in NAMES] == pytest.approx(list(2.0 * b), abs=1e-12)


def test_main_effects_refuse_a_factor_at_one_level_only():
    coded = np.array([[1.0, -1.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="X1"):
        pfr.main_effects(coded, [1.0, 2.0], ["X1", "X2"])


@pytest.mark.parametrize("name", ["table4_plackett_burman", "table6_steepest_ascent"])
def test_correlation_of_a_table_with_itself_and_a_linear_transform(tables, name):
    y = tables[name]["impact_force_N"].to_numpy(float)
    assert pfr.correlation(y, y) == pytest.approx({"r": 1.0, "slope": 1.0}, abs=1e-12)
    assert pfr.correlation(y, 0.37 * y + 4.0) == pytest.approx({"r": 1.0, "slope": 0.37}, abs=1e-12)
    assert pfr.correlation(y, -2.5 * y + 30.0) == pytest.approx({"r": -1.0, "slope": -2.5}, abs=1e-12)
    c = pfr.correlation(y, np.full_like(y, 3.0))
    assert c["r"] is None and c["slope"] == pytest.approx(0.0, abs=1e-12)


def test_correlation_against_numpy(tables):
    x = tables["table4_plackett_burman"]["impact_force_N"].to_numpy(float)
    y = tables["table4_plackett_burman"]["X5"].to_numpy(float) + 0.1 * x  # not a linear transform of x
    c = pfr.correlation(x, y)
    assert c["r"] == pytest.approx(np.corrcoef(x, y)[0, 1], rel=1e-12)
    assert c["slope"] == pytest.approx(np.polyfit(x, y, 1)[0], rel=1e-12)


def test_compare_of_a_scaled_copy(tables):
    t4, t6 = tables["table4_plackett_burman"], tables["table6_steepest_ascent"]
    e4, e6 = t4["impact_force_N"].to_numpy(float), t6["impact_force_N"].to_numpy(float)
    out = pfr.compare(t4, e4, 0.5 * e4 + 1.0, e6, 0.5 * e6 + 1.0, NAMES)
    for name in NAMES:
        fx = out["main_effects_N"][name]
        assert fx["ours"] == pytest.approx(0.5 * fx["edem"], abs=1e-12)
    assert out["screening"]["slope"] == pytest.approx(0.5) and out["screening"]["r"] == pytest.approx(1.0)
    assert out["path"]["edem_range_N"] == pytest.approx(15.04 - 9.43)
    assert out["path"]["ours_range_N"] == pytest.approx(0.5 * (15.04 - 9.43))
    assert out["path"]["range_fraction"] == pytest.approx(0.5)


def test_paper_centre_points(tables):
    centre = pfr.centre_points(tables["table8_box_behnken"])
    printed = [14.24, 12.89, 12.88, 12.85, 14.67]  # Table 8's runs 2, 10, 11, 12, 14
    assert centre["forces_N"] == printed
    assert centre["sd_N"] == pytest.approx(statistics.stdev(printed), rel=1e-12)
    assert centre["range_N"] == pytest.approx(14.67 - 12.85)


def test_settings_decode_the_tables_with_the_plans_ranges(tables, plan):
    t4 = pfr.screening_settings(tables["table4_plackett_burman"], plan.factors)
    assert len(t4) == 12
    run1 = tables["table4_plackett_burman"].iloc[0]
    for f in plan.factors:
        assert t4[0][f.name] == pytest.approx(f.high if run1[f.name] > 0 else f.low, rel=1e-12)
    t6 = pfr.path_settings(tables["table6_steepest_ascent"], plan.factors)
    assert len(t6) == 6
    assert t6[0]["X2"] == 0.73 and t6[0]["X4"] == 0.29
    assert t6[5]["X9"] == pytest.approx(2.20e-3, rel=1e-12)  # mm in the table, m on the card
    for f in plan.factors:
        if f.name not in ("X2", "X4", "X9"):
            assert all(row[f.name] == pytest.approx(0.5 * (f.low + f.high)) for row in t6)


def test_run_rows_means_sds_and_restitution():
    settings = {"table4": [{"X1": 1.0}], "table6": [{"X1": 2.0}]}
    edem = {"table4": [10.0], "table6": [12.0]}

    def summary(sampled, inst, e=None):
        s = {"peak_force_N": {"sampled": sampled, "instantaneous": inst}, "particle_count": 5}
        if e is not None:
            s["restitution_coefficient"] = e
        return {"response": sampled, "summary": s}

    results = [summary(9.0, 11.0), summary(11.0, 13.0), summary(8.0, 9.0, 0.2), summary(8.0, 9.0, 0.3)]
    rows = pfr.run_rows(settings, edem, [0, 1], results)
    r4, r6 = rows["table4"][0], rows["table6"][0]
    assert r4["sampled"]["mean_N"] == 10.0 and r4["sampled"]["sd_N"] == pytest.approx(2**0.5)
    assert r4["instantaneous"]["values_N"] == [11.0, 13.0] and "restitution" not in r4
    assert r6["sampled"]["sd_N"] == 0.0 and r6["edem_N"] == 12.0
    assert r6["restitution"]["mean"] == pytest.approx(0.25)


@pytest.mark.parametrize(
    "item, message",
    [("bond.radius", "PATH=VALUE"), ("=3", "PATH=VALUE"), ("bond.radius=big", "a number"),
     ("bond.radius=nan", "finite")],
)
def test_parse_sets_refuses(item, message):
    with pytest.raises(ValueError, match=message):
        pfr.parse_sets([item])


def test_parse_sets():
    parsed = pfr.parse_sets(["bond.radius=1.5e-3", " density = 300"])
    assert parsed == {"bond.radius": 1.5e-3, "density": 300.0}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "bond.radius=1.5e-3"], "factor X9"),
        (["--set", "no.such.path=1"], "not a parameter"),
        (["--card", "no-such-card"], "no-such-card"),
        (["--particle-radius-mm", "-1"], "particle-radius-mm"),
    ],
)
def test_cli_refuses_bad_input_with_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "r.json"
    try:
        code = pfr.main([*argv, "--out", str(out)])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and not out.with_suffix(".json.jsonl").exists()
