"""Replicates side by side, the command line, and the simulated free fall against the ballistic start."""

import json

import numpy as np
import pytest
from click.testing import CliRunner
from rich.console import Console

from materials import Library
from workbench.cli.drop import drop
from workbench.drop import DropConfig, run_drop
from workbench.drop.report import summary_renderable

# very short, coarse drops: the checks are about bookkeeping, not about the force's value
SHORT = dict(particle_radius_mm=2.5, after_impact_ms=10.0)  # one 100 Hz frame after touch-down


def test_replicates_run_in_workers_with_an_in_memory_card(tmp_path):
    card = Library().resolve("sunflower-pot-50").derive({"bond.radius": 1.4e-3}, version="3.1.1", note="test")
    cfg = DropConfig(card=card, replicates=2, workers=2, **SHORT)
    res = run_drop(cfg, out=tmp_path / "r.h5", progress=False)
    assert [p.name for p in res.out] == ["r-1.h5", "r-2.h5"] and all(p.exists() for p in res.out)
    reps = res.replicates
    assert [r["seed"] for r in reps] == [0, 1]
    assert all(r["card"] == "sunflower-pot-50@3.1.1" for r in reps)  # the derived card reached the workers
    assert reps[0]["lattice_turn_deg"] == 0.0 and reps[1]["lattice_turn_deg"] > 0.0
    stats = res.summary["replicates"]["statistics"]["peak_force_N"]["instantaneous"]
    values = [r["peak_force_N"]["instantaneous"] for r in reps]
    assert stats["values"] == values
    assert stats["mean"] == pytest.approx(np.mean(values), rel=1e-12)
    assert stats["sd"] == pytest.approx(np.std(values, ddof=1), rel=1e-12)  # sample sd, as in Table 2
    assert res.summary["peak_force_N"]["instantaneous"] == pytest.approx(np.mean(values), rel=1e-12)
    # the printed table has a column per replicate, then mean and sd (the paper's Table 2 layout)
    console = Console(record=True, width=200)
    console.print(summary_renderable(res.summary))
    text = console.export_text()
    row = next(line for line in text.splitlines() if "peak force, instantaneous" in line)
    cells = [c.strip() for c in row.split("│")[2:-1]]
    expected = [*values, stats["mean"], stats["sd"]]
    assert cells == [f"{v:.3f}" for v in expected]


def test_cli_prints_json_and_a_table(tmp_path):
    args = ["--particle-radius-mm", "2.5", "--after-impact-ms", "10"]
    result = CliRunner().invoke(drop, [*args, "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)  # stdout carries the JSON only
    assert set(summary["peak_force_N"]) == {"instantaneous", "sampled", "tekscan", "tekscan_frame_average"}
    assert summary["card"] == "sunflower-pot-50@3.1.0" and summary["target_N"] == 11.78
    # the headline compares under the model the card's calibration matched, the target's model beside it
    assert (summary["measurement_model"], summary["target_measurement_model"]) == ("sampled", "tekscan")
    errors = summary["relative_error_by_model_pct"]
    assert summary["relative_error_pct"] == errors["sampled"]
    sampled = summary["peak_force_N"]["sampled"]
    assert errors["sampled"] == pytest.approx(100 * (sampled / 11.78 - 1), rel=1e-12)
    assert set(errors) == set(summary["peak_force_N"])
    result = CliRunner().invoke(drop, [*args, "--rrd", str(tmp_path / "d.rrd")])
    assert result.exit_code == 0, result.output
    assert "peak force, instantaneous (N)" in result.stdout
    headline = " ".join(result.stdout.split())
    matched = "(sampled, the model the card's calibration matched) against the measured 11.78 N (tekscan)"
    assert matched in headline
    assert "rerun " in result.stdout and (tmp_path / "d.rrd").exists()


def test_simulated_fall_meets_the_plate_as_the_ballistic_start_does():
    # From 5 mm the simulated fall takes 32 ms. The integrator's velocity is exact under constant gravity
    # and its position lags by g dt t / 2 (< 1 um), so the two impacts differ only in where the contact
    # starts within a step. At the automatic step (19 us here) that moves the instantaneous peak by ~2 %,
    # so the step is set to 5 us, where the two agree to 1e-4 (measured); the bar is 0.5 % (1 % for the
    # frame averages, which also shift by the sub-interval offset of the frame grid).
    # (the touching pot: this compares two starts of one fall, not pot models)
    common = dict(height_mm=5.0, time_step_s=5e-6, assembly="touching", **SHORT)
    ballistic = run_drop(DropConfig(**common), progress=False).summary
    simulated = run_drop(DropConfig(free_fall="simulate", **common), progress=False).summary
    assert simulated["time_since_release_at_start_s"] == 0.0
    assert ballistic["time_since_release_at_start_s"] == pytest.approx(np.sqrt(2 * 0.0045 / 9.81), rel=1e-9)
    assert simulated["simulated_time_s"] > 0.032 > ballistic["simulated_time_s"] - 0.010
    assert simulated["peak_force_N"]["instantaneous"] == pytest.approx(
        ballistic["peak_force_N"]["instantaneous"], rel=0.005
    )
    assert simulated["peak_force_N"]["tekscan_frame_average"] == pytest.approx(
        ballistic["peak_force_N"]["tekscan_frame_average"], rel=0.01
    )
    assert simulated["impulse_Ns"] == pytest.approx(ballistic["impulse_Ns"], rel=0.005)
