"""Bad input fails before any simulation, with a message naming the field; the pot is placed as asked."""

import math
import pickle

import numpy as np
import pytest
from click.testing import CliRunner
from pydantic import ValidationError

import workbench.drop.study as study
from materials import Library
from workbench.cli.drop import drop
from workbench.drop import DropConfig, DropError, resolve, run_drop
from workbench.drop.scene import pot_particles

G = 9.81


@pytest.fixture
def no_simulation(monkeypatch):
    """Any attempt to simulate fails the test: errors must come from the checks before it."""

    def boom(*args, **kwargs):
        raise AssertionError("a simulation was started")

    monkeypatch.setattr(study, "run_replicate", boom)
    monkeypatch.setattr(study, "_run_parallel", boom)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("height_mm", -10.0, "greater than 0"),
        ("tilt_deg", 95.0, "less than or equal to 90"),
        ("tilt_deg", -91.0, "greater than or equal to -90"),
        ("replicates", 0, "greater than or equal to 1"),
        ("device", "gpu", "cpu"),
        ("after_impact_ms", 0.0, "greater than 0"),
    ],
)
def test_config_refuses_out_of_range_values(field, value, message):
    with pytest.raises(ValidationError, match=message) as err:
        DropConfig(**{field: value})
    assert err.value.errors()[0]["loc"][0] == field


def test_config_refuses_unknown_fields():
    with pytest.raises(ValidationError, match="drop_height"):
        DropConfig(drop_height=0.35)


def test_run_refuses_bad_input_before_simulating(tmp_path, no_simulation):
    with pytest.raises(DropError, match=r"^card: cannot resolve 'no-such-pot'"):
        run_drop(DropConfig(card="no-such-pot"))
    with pytest.raises(DropError, match=r"^plate_card: cannot resolve 'wood'"):
        run_drop(DropConfig(plate_card="wood"))
    with pytest.raises(DropError, match=r"^out: folder .*missing does not exist"):
        run_drop(DropConfig(), out=tmp_path / "missing" / "r.h5")
    (tmp_path / "r.rrd").mkdir()
    with pytest.raises(DropError, match=r"^rrd: .* is a folder"):
        run_drop(DropConfig(), rrd=tmp_path / "r.rrd")
    with pytest.raises(DropError, match=r"^out: .* should end in \.h5"):
        run_drop(DropConfig(), out=tmp_path / "r.txt")
    with pytest.raises(DropError, match=r"^frame_rate_hz: .*whole multiple"):
        run_drop(DropConfig(frame_rate_hz=30.0))  # 33.3 ms is not a multiple of 0.1 ms
    with pytest.raises(DropError, match=r"^after_impact_ms: .*shorter than one sensor frame"):
        run_drop(DropConfig(after_impact_ms=5.0))
    with pytest.raises(DropError, match=r"^start_gap_mm"):
        run_drop(DropConfig(height_mm=0.2))  # below the 0.5 mm ballistic start gap
    with pytest.raises(DropError, match=r"^contact_radius_mm: 13.2 mm is too large"):
        run_drop(DropConfig(particle_radius_mm=12.0))  # the card's gapped pot is packed at 1.1 x 12 mm
    with pytest.raises(DropError, match=r"^particle_radius_mm: .*too large"):
        run_drop(DropConfig(particle_radius_mm=12.0, assembly="touching"))
    with pytest.raises(DropError, match=r"^contact_radius_mm: 1.5 mm is below the particle radius"):
        run_drop(DropConfig(particle_radius_mm=2.0, contact_radius_mm=1.5))
    with pytest.raises(DropError, match=r"^assembly: 'gapped' needs a contact radius above"):
        run_drop(DropConfig(particle_radius_mm=2.0, contact_radius_mm=2.0))
    with pytest.raises(DropError, match=r"^scan_time_ms: 12 ms is longer than one sensor frame"):
        run_drop(DropConfig(scan_time_ms=12.0))
    with pytest.raises(DropError, match=r"^time_step_s: .*divide"):
        run_drop(DropConfig(time_step_s=3e-6))
    with pytest.raises(DropError, match=r"^device: 'tpu'"):
        run_drop(DropConfig(), device="tpu")
    assert list(tmp_path.iterdir()) == [tmp_path / "r.rrd"]  # nothing written


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--card", "no-such-pot"], "--card: cannot resolve 'no-such-pot'"),
        (["--height-mm", "-5"], "--height-mm: Input should be greater than 0"),
        (["--tilt-deg", "120"], "--tilt-deg: Input should be less than or equal to 90"),
        (["--out", "/nonexistent-folder/r.h5"], "--out: folder /nonexistent-folder does not exist"),
    ],
)
def test_cli_reports_bad_input_with_status_2(args, message, no_simulation):
    result = CliRunner().invoke(drop, args)
    assert result.exit_code == 2
    assert message in result.output + (result.stderr or "")


def test_pot_is_placed_in_the_exact_free_fall_state():
    rd = resolve(DropConfig(particle_radius_mm=2.5))
    p = pot_particles(rd, seed=0)
    # density scaled so the packed pot weighs bulk density x frustum volume
    volume = 0.050 / 3.0 * (0.050**2 + 0.022**2 + 0.050 * 0.022)
    assert p.pot_mass == pytest.approx(290.2 * volume, rel=1e-12)
    assert p.pot_mass == pytest.approx(19.75e-3, rel=1e-3)
    mass = p.particle_density * 4.0 / 3.0 * np.pi * p.radius**3
    centre = mass @ p.position / mass.sum()
    assert np.allclose(centre[:2], 0.0, atol=1e-12)  # over the sensor's centre
    assert (p.position[:, 2] - p.radius).min() == pytest.approx(0.5e-3, abs=1e-12)  # the start gap
    speed = math.sqrt(2.0 * G * (0.35 - 0.5e-3))  # fallen 349.5 mm from rest
    assert np.allclose(p.velocity, [0.0, 0.0, -speed], atol=1e-12)
    assert p.impact_speed == pytest.approx(2.6205, abs=1e-4)  # sqrt(2 g 0.35 m)
    # the gap closes in t with 0.5 mm = v t + g t^2 / 2
    t = p.time_to_contact
    assert speed * t + G * t * t / 2.0 == pytest.approx(0.5e-3, rel=1e-9)


def test_tilt_turns_the_pot_about_a_horizontal_axis():
    flat = pot_particles(resolve(DropConfig(particle_radius_mm=2.5)), seed=0)
    tilted = pot_particles(resolve(DropConfig(particle_radius_mm=2.5, tilt_deg=30.0)), seed=0)
    top = flat.position[:, 2] > flat.position[:, 2].max() - 1e-9  # the wide face's layer
    axis = tilted.position[top].mean(axis=0) - tilted.position.mean(axis=0)
    angle = math.degrees(math.acos(axis[2] / np.linalg.norm(axis)))
    assert angle == pytest.approx(30.0, abs=1e-9)
    assert abs(axis[0]) < 1e-12  # turned about x: the axis stays in the y-z plane
    assert (tilted.position[:, 2] - tilted.radius).min() == pytest.approx(0.5e-3, abs=1e-12)
    # rigid turn: distances between spheres are kept
    i, j = flat.bond_pairs[:50].T
    np.testing.assert_allclose(
        np.linalg.norm(flat.position[i] - flat.position[j], axis=1),
        np.linalg.norm(tilted.position[i] - tilted.position[j], axis=1),
        rtol=1e-12,
    )


def test_replicate_seeds_turn_the_lattice_but_keep_the_mass():
    rd = resolve(DropConfig(particle_radius_mm=2.5))
    a, b = pot_particles(rd, seed=0), pot_particles(rd, seed=1)
    assert a.lattice_turn_deg == 0.0 and 0.0 < b.lattice_turn_deg < 90.0
    assert not (len(a.radius) == len(b.radius) and np.allclose(a.position, b.position))
    assert b.pot_mass == pytest.approx(a.pot_mass, rel=1e-12)  # density scaling absorbs the count


def test_in_memory_card_is_used_as_given():
    lib = Library()
    card = lib.resolve("sunflower-pot-50").derive({"bond.radius": 1.4e-3}, version="3.1.1", note="test")
    rd = resolve(DropConfig(card=card, particle_radius_mm=2.5), lib)
    assert rd.pot.ref == "sunflower-pot-50@3.1.1" and rd.pot.bond.radius.value == 1.4e-3
    assert rd.measurement_model == "tekscan" and rd.target_force == 11.78
    cfg = DropConfig(card=card)
    assert pickle.loads(pickle.dumps(cfg)) == cfg  # the calibration ships configs to worker processes
