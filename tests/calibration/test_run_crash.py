"""Crash test with real drop simulations: SIGKILL a `workbench calibrate` mid-run, rerun, and the
result equals an uninterrupted run, with no simulation lost or repeated."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest
from click.testing import CliRunner
from runfns import cli_command, comparable_summary, factors_toml

from materials import load_card
from workbench.cli.main import main

# A tiny plan: coarse particles (R = 3 mm, about 200 spheres) and a short run after the impact, so
# each simulation takes a fraction of a second. 2 factors: a bracket of 2 corners (all low, all high:
# within the 50 % tolerance they bracket the target), 4 Plackett-Burman runs + 1 centre, a 3-point
# path, a faced central composite of 8 runs, 1 verification run: 19 simulations.
TINY_PLAN = """
name = "tiny"
base_card = "sunflower-pot-50@1.0.0"
new_version = "1.1.0"
note = "crash-test calibration"

[target]
measurement_model = "sampled"
tolerance_pct = 50.0

[drop]
particle_radius_mm = 3.0
after_impact_ms = 10.0

""" + factors_toml("X4", "X9") + """
[stages.path]
steps = 2
min_factors = 2
max_factors = 2

[stages.rsm]
design = "central_composite"
center_points = 0

[stages.verify]
runs = 1

[stages.refine]
enabled = false
"""

CHECKPOINT_POINTS = {"bracket": 2, "screening": 5, "path": 3, "rsm": 8, "verify": 1}


@pytest.mark.slow
def test_sigkill_mid_run_then_rerun_equals_uninterrupted(tmp_path):
    plan = tmp_path / "tiny.toml"
    plan.write_text(TINY_PLAN)

    # the uninterrupted run, in this process, through the same command
    result = CliRunner().invoke(main, ["calibrate", str(plan), "--out", str(tmp_path / "a"), "--library",
                                       str(tmp_path / "lib-a"), "--workers", "1", "--json", "--quiet"])
    assert result.exit_code == 0, result.output
    uninterrupted = json.loads(result.stdout)
    assert uninterrupted["simulations"] == sum(CHECKPOINT_POINTS.values())

    # the same command in a subprocess, killed with SIGKILL once the path stage has started
    out_b = tmp_path / "b"
    args = ["calibrate", str(plan), "--out", str(out_b), "--library", str(tmp_path / "lib-b"),
            "--workers", "1", "--json", "--quiet"]
    proc = subprocess.Popen(cli_command(args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    path_ck = out_b / "checkpoints" / "path.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if path_ck.exists() and path_ck.read_bytes().count(b"\n") >= 1:
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    assert not (out_b / "summary.json").exists()
    done_before = {s: (out_b / "checkpoints" / f"{s}.jsonl").read_text().count("\n")
                   for s in CHECKPOINT_POINTS if (out_b / "checkpoints" / f"{s}.jsonl").exists()}
    assert done_before["screening"] == 5 and 1 <= done_before["path"] < 3

    # rerun: resumes and finishes
    rerun = subprocess.run(cli_command(args), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    resumed = json.loads(rerun.stdout)
    assert comparable_summary(resumed) == comparable_summary(uninterrupted)
    # no point lost or repeated: each checkpoint holds each point exactly once
    for stage, count in CHECKPOINT_POINTS.items():
        lines = (out_b / "checkpoints" / f"{stage}.jsonl").read_text().splitlines()
        keys = [json.loads(line)["key"] for line in lines]
        assert len(keys) == count == len(set(keys)), stage
    # and the calibrated card is the same card, byte for byte in content
    assert resumed["card"]["content_hash"] == uninterrupted["card"]["content_hash"]
    # calibrated at R = 3 mm, the card says so: the card's contact/particle ratio (1.05) is kept
    card = load_card(resumed["card"]["path"])
    assert card.particle_model.particle_radius == pytest.approx(3.0e-3, rel=1e-12)
    assert card.particle_model.contact_radius == pytest.approx(3.15e-3, rel=1e-12)
    assert card.calibration.measurement_model == "sampled"
    assert card.get("bond.radius") == pytest.approx(resumed["verification"]["values"]["X9"], rel=1e-12)
