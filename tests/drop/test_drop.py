"""End-to-end drops: momentum balance, the sensor by hand, same particles give the same force, files."""

import json
import math

import numpy as np
import pytest

from geometry import fill_solid, primitives
from workbench.drop import DropConfig, run_drop
from workbench.engine import EngineOptions, SceneBuilder, Simulation
from workbench.recording import entity_paths
from workbench.results import read_results

G = 9.81


def test_momentum_balance(coarse_drop):
    # Impulse of the plate on the pot + gravity's impulse = the pot's momentum change, at every output.
    # The engine sums the plate force every step and integrates the same forces, so only round-off and
    # the explicit integrator separate the two sides; the bar is 1 % of the total plate impulse.
    _, out, _ = coarse_drop
    r = read_results(out)
    m = r.particle_mass
    momentum = np.einsum("n,tnk->tk", m, r.particle_velocity)
    gravity_impulse = np.outer(r.time, [0.0, 0.0, -G * m.sum()])
    plate_on_pot = -r.walls["plate"].impulse
    lhs = plate_on_pot + gravity_impulse
    rhs = momentum - momentum[0]
    scale = np.linalg.norm(plate_on_pot[-1])
    assert scale > 0.05  # the pot (19.75 g at 2.62 m/s, 0.052 kg m/s) did hit the plate
    assert np.max(np.linalg.norm(lhs - rhs, axis=1)) <= 0.01 * scale


def test_tekscan_frame_average_is_the_frame_average_of_the_plate_impulse(coarse_drop):
    # By hand, from /walls/plate/impulse only: for each frame phase, frames of 10 ms whose boundaries fall at
    # phase + j * 10 ms; frame force = (I(end) - I(start)) / 10 ms with I = 0 before the run starts; the
    # peak is the largest frame that ends within the record. Without saturation and with every contact on
    # the mat (both asserted), the sensor's total must equal it to round-off (rel 1e-9: sums of ~100
    # terms in a different order).
    result, out, _ = coarse_drop
    r = read_results(out)
    s = result.summary
    assert s["max_sensel_pressure_Pa"] < 0.179e6 and s["impulse_off_sensor_Ns"] == 0.0
    t = r.time
    normal_impulse = -r.walls["plate"].impulse[:, 2]
    period = 0.01
    sensor = r.groups["sensor"].arrays
    hand = []
    for phase, peak in zip(sensor["phase"], sensor["frame_average_peak_force"], strict=True):
        bounds = np.arange(phase - period, t[-1] + 1e-9, period)
        impulse = np.where(bounds <= 0.0, 0.0, np.interp(bounds, t, normal_impulse))
        frames = np.diff(impulse) / period
        hand.append(frames.max())
        assert peak == pytest.approx(frames.max(), rel=1e-9, abs=1e-12)
    assert len(hand) == 100  # 10 ms frames stepped at the 0.1 ms output interval
    assert s["peak_force_N"]["tekscan_frame_average"] == pytest.approx(np.mean(hand), rel=1e-9)
    assert s["tekscan_frame_average_phases_N"]["max"] == pytest.approx(max(hand), rel=1e-9)
    # the frame average can never exceed the total impulse over one frame period
    assert max(hand) <= normal_impulse[-1] / period + 1e-9


def test_sampled_and_instantaneous_models_from_the_file(coarse_drop):
    result, out, _ = coarse_drop
    r = read_results(out)
    plate = r.walls["plate"]
    s = result.summary["peak_force_N"]
    assert s["instantaneous"] == pytest.approx(np.max(plate.peak_normal_force), rel=1e-12)
    # sampled every 1 ms = every 10th output of the force at the output step, for each of the 10 save phases
    by_phase = [np.max(-plate.force[p::10, 2]) for p in range(10)]
    phases = result.summary["sampled_phases_N"]
    assert phases["phase0"] == pytest.approx(by_phase[0], rel=1e-12)
    assert s["sampled"] == pytest.approx(np.mean(by_phase), rel=1e-12)
    assert (phases["min"], phases["max"]) == pytest.approx((min(by_phase), max(by_phase)), rel=1e-12)
    assert max(by_phase) <= s["instantaneous"]
    np.testing.assert_allclose(r.groups["sensor"].arrays["sampled_peak_force"], by_phase, rtol=1e-12)


def _paper_pot(radius, gap, height):
    """The paper's pot built by hand as the built-in card's gapped lattice (packed at the contact radius
    1.1 R, physical radius R): positions (m), radii, bonds, particle density, start speed."""
    solid = primitives.frustum(top_edge=0.050, bottom_edge=0.022, height=0.050)
    pk = fill_solid(
        solid, particle_radius=radius, packing="simple_cubic", contact_radius=1.1 * radius, assembly="gapped"
    )
    assert np.all(pk.radii == radius) and pk.unbonded_count == 0
    volume = 0.050 / 3.0 * (0.050**2 + 0.022**2 + 0.050 * 0.022)  # frustum, 6.807e-5 m^3
    density = 290.2 * volume / np.sum(4.0 / 3.0 * np.pi * pk.radii**3)  # pot mass 19.75 g
    pos = pk.positions - pk.positions.mean(axis=0)
    pos[:, 2] += gap - (pos[:, 2] - pk.radii).min()
    return pos, pk.radii, pk.bond_pairs, density, math.sqrt(2.0 * G * (height - gap))


def _paper_scene(pos, rad, pairs, density, speed, time_step):
    """SceneBuilder by hand with the cards' values typed in from docs/architecture.md (reference test)."""
    b = SceneBuilder(gravity=(0.0, 0.0, -G))
    pot = b.add_material("pot", density=density, poisson_ratio=0.38, shear_modulus=1.35e6)
    steel = b.add_material("steel", density=7850.0, poisson_ratio=0.28, shear_modulus=8.2e10)
    b.set_interaction(pot, steel, restitution=0.225, static_friction=0.79, rolling_friction=0.35)
    b.set_interaction(pot, pot, restitution=0.325, static_friction=0.89, rolling_friction=0.40)
    b.add_spheres(pos, rad, pot, velocity=np.tile([0.0, 0.0, -speed], (len(rad), 1)))
    b.add_bonds(
        pairs,
        normal_stiffness=0.85e6,
        shear_stiffness=0.85e6,
        normal_strength=2.25e4,
        shear_strength=2.25e4,
        radius=1.32e-3,  # card 3.1.0
    )
    b.add_plane_wall("plate", steel, point=(0, 0, 0), normal=(0, 0, 1))
    # the drop's instability bound (its contacts reach 0.57 R* at R = 1 mm); it changes no force
    return b.finalize(device="cpu", options=EngineOptions(time_step=time_step, max_overlap_ratio=1.0))


def test_same_particles_give_the_same_force_as_the_engine_directly(coarse_drop):
    # The paper's pot, cards' values typed in from docs/architecture.md (reference test), built straight
    # through SceneBuilder with the drop's time step: the largest plate force over every step must be the
    # drop's instantaneous peak. Positions agree only to round-off (the drop centres on the mass-weighted
    # centre), and the bonded impact amplifies that: moving every sphere by 1e-16 m moves the peak by
    # 1.3e-5 (measured at R = 1 mm), so rel 1e-4; a different time step or card value moves it by
    # percents.
    result, _, _ = coarse_drop
    s = result.summary
    pos, rad, pairs, density, speed = _paper_pot(2.5e-3, 0.5e-3, 0.35)
    assert len(rad) == s["particle_count"] and len(pairs) == s["bond_count"]
    model = _paper_scene(pos, rad, pairs, density, speed, s["time_step_s"])
    frames = Simulation(model).run(s["simulated_time_s"], 1e-4)
    direct = max(float(f.wall_peak_normal_force[0]) for f in frames)
    assert s["peak_force_N"]["instantaneous"] == pytest.approx(direct, rel=1e-4)
    assert s["pot_mass_kg"] == pytest.approx(19.75e-3, rel=2e-3)  # 290.2 kg/m^3 x 6.807e-5 m^3


def test_results_file_holds_sensor_summary_and_cards(coarse_drop):
    result, out, _ = coarse_drop
    r = read_results(out, particles=False)
    s = result.summary
    assert json.loads(r.groups["summary"].attrs["json"]) == json.loads(json.dumps(s))
    cards = r.cards if isinstance(r.cards, dict) else json.loads(r.cards)
    assert cards["pot"]["content_hash"] == s["card_hash"]
    assert cards["plate"]["name"] == "q235-steel"
    sensor = r.groups["sensor"].arrays
    assert sensor["frame_pressure"].shape[1:] == (44, 44)
    assert sensor["frame_force"].shape == sensor["frame_time"].shape
    assert r.groups["sensor"].attrs["frame_rate_Hz"] == 100.0


def test_recording_reads_back(coarse_drop):
    _, _, rrd = coarse_drop
    paths = entity_paths(rrd)  # runs `rerun rrd verify` first and raises if it fails
    expected = {
        "/world/particles",
        "/world/bonds/intact",
        "/world/bonds/broken",
        "/world/walls/plate",
        "/walls/plate/force",
        "/force/instantaneous",
        "/force/sampled",
        "/force/tekscan",
        "/sensor/pressure",
        "/sensor_live/pressure",
        "/summary",
    }
    assert expected <= paths


@pytest.mark.slow
def test_default_drop_peak_is_the_engines_for_the_same_particles():
    # The default drop (R = 1 mm packed at 1.1 mm: 5294 spheres, 14777 bonds), one sensor frame after
    # touch-down (~10 s), against the same particles built straight through SceneBuilder and run to just
    # past the peak (tolerance: see the test above).
    result = run_drop(DropConfig(after_impact_ms=10.0), progress=False)
    s = result.summary
    assert s["particle_count"] == 5294 and s["bond_count"] == 14777  # simple cubic at 1.1 mm
    assert s["assembly"] == "gapped" and s["unbonded_particle_count"] == 0
    peak_time = s["peak_time_s"]["instantaneous"]
    assert peak_time < 10e-3
    pos, rad, pairs, density, speed = _paper_pot(1e-3, 0.5e-3, 0.35)
    model = _paper_scene(pos, rad, pairs, density, speed, s["time_step_s"])
    frames = Simulation(model).run(math.ceil(peak_time / 1e-4) * 1e-4 + 2e-4, 1e-4)
    direct = max(float(f.wall_peak_normal_force[0]) for f in frames)
    assert s["peak_force_N"]["instantaneous"] == pytest.approx(direct, rel=1e-4)
