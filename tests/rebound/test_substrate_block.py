"""The substrate block: the pot card's bonded material in a ring knife, and the push read from momentum."""

import math

import numpy as np
import pytest

from materials import Library
from workbench.bulk_tests.rebound import rebound_config, run_rebound, surface_push
from workbench.drop import DropConfig, resolve
from workbench.drop.substrate import RING_KNIFE_DIAMETER, RING_KNIFE_HEIGHT, substrate_block

G = 9.81


def test_surface_push_is_zero_in_free_flight_and_the_push_where_there_is_one():
    m, dt = 0.02, 1e-4
    t = np.arange(200) * dt
    # free fall down, then a constant upward push of 3 N from output 50 to 120, then free flight again
    force = np.where((t > t[50]) & (t <= t[120]), 3.0, 0.0)
    p = np.cumsum(np.r_[0.0, (force[1:] - m * G) * dt]) - m * 2.0
    push = surface_push({"momentum": np.c_[0 * p, 0 * p, p], "time": t}, m, G, dt)
    np.testing.assert_allclose(push["peak_normal_force"], force, atol=1e-9)
    np.testing.assert_allclose(push["normal_impulse"][-1], 3.0 * 70 * dt, rtol=1e-9)
    assert np.all(push["peak_normal_force"][:51] == 0.0) and np.all(push["peak_normal_force"][121:] == 0.0)


def test_block_fills_the_ring_knife_with_the_pot_material_and_holds_its_bottom_and_rim():
    rd = resolve(DropConfig(particle_radius_mm=2.0))
    block = substrate_block(rd, seed=1000)
    volume = math.pi * (0.5 * RING_KNIFE_DIAMETER) ** 2 * RING_KNIFE_HEIGHT
    assert block.mass == pytest.approx(rd.pot.density.value * volume, rel=1e-9)  # bulk density x knife volume
    assert np.all(block.radius == rd.particle_radius)
    reach = rd.contact_radius
    bottom = block.position[:, 2] < 2 * reach
    rim = np.hypot(block.position[:, 0], block.position[:, 1]) > 0.5 * RING_KNIFE_DIAMETER - 2 * reach
    assert np.array_equal(block.held, bottom | rim) and 0 < block.held.sum() < len(block.held)
    assert block.top <= RING_KNIFE_HEIGHT + 1e-12 and len(block.bond_pairs) > 0


def test_rebound_on_substrate_uses_the_block_unless_a_plane_is_asked_for():
    pot = Library().resolve("sunflower-pot-50")
    cfg = rebound_config(plate_card=pot.name, after_impact_ms=12.0, particle_radius_mm=2.5)
    block = run_rebound(cfg, progress=False).summary
    assert block["study"] == "rebound_block" and block["surface_card"] == pot.ref
    info = block["substrate_block"]
    assert info["diameter_m"] == RING_KNIFE_DIAMETER and info["held_count"] < info["particle_count"]
    plane = run_rebound(cfg, progress=False, substrate="plane").summary
    assert plane["study"] == "rebound" and "substrate_block" not in plane
    steel = run_rebound(rebound_config(after_impact_ms=12.0, particle_radius_mm=2.5), progress=False).summary
    assert steel["study"] == "rebound"  # the block is the substrate's; steel is the plate itself
