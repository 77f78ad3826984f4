"""Gapped bodies packed at a radius between the physical and the contact radius (``packing_radius``)."""

import numpy as np
import pytest

from geometry import MeshError, fill_solid, primitives


@pytest.fixture(scope="module")
def cube():
    return primitives.box(0.012, 0.012, 0.012)


def test_default_packing_radius_is_the_contact_radius(cube):
    a = fill_solid(cube, 0.001, "simple_cubic", contact_radius=0.0011, assembly="gapped")
    b = fill_solid(cube, 0.001, "simple_cubic", contact_radius=0.0011, assembly="gapped",
                   packing_radius=0.0011)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.bond_pairs, b.bond_pairs)


def test_lattice_pitch_is_twice_the_packing_radius_and_radii_are_kept(cube):
    pk = fill_solid(cube, 0.001, "simple_cubic", contact_radius=0.0012, assembly="gapped",
                   packing_radius=0.00105)
    d = np.linalg.norm(pk.positions[pk.bond_pairs[:, 0]] - pk.positions[pk.bond_pairs[:, 1]], axis=1)
    # a lattice packed at P: neighbours 2P apart; bonds reach 2 rc = 2.4 mm, so only the face neighbours
    # (2.1 mm) bond, not the diagonals (2.97 mm)
    assert np.allclose(d, 2 * 0.00105)
    assert np.allclose(pk.radii, 0.001) and np.allclose(pk.contact_radii, 0.0012)


def test_random_packing_below_the_contact_radius_bonds_near_neighbours():
    """Packed at rc, a random packing bonds only touching contact spheres; packed at P < rc, every pair
    within 2 rc bonds, so fewer spheres are left without a bond."""
    solid = primitives.box(0.016, 0.016, 0.016)
    at_rc = fill_solid(solid, 0.001, "random", contact_radius=0.00108, assembly="gapped",
                   packing_radius=0.00108)
    below = fill_solid(solid, 0.001, "random", contact_radius=0.00108, assembly="gapped",
                   packing_radius=0.00105)
    assert below.bond_count / below.particle_count > at_rc.bond_count / at_rc.particle_count
    assert below.unbonded_count / below.particle_count < at_rc.unbonded_count / max(at_rc.particle_count, 1)
    i, j = below.bond_pairs.T
    d = np.linalg.norm(below.positions[i] - below.positions[j], axis=1)
    assert d.max() <= 2 * 0.00108 * (1 + 1e-9)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(assembly="touching", packing_radius=0.00105), "'gapped' only"),
        (dict(assembly="gapped",
                   packing_radius=0.001), "above particle_radius"),
        (dict(assembly="gapped",
                   packing_radius=0.0012), "at most contact_radius"),
        (dict(assembly="gapped",
                   packing_radius=float("nan")), "packing_radius"),
    ],
)
def test_bad_packing_radius_refused_naming_it(cube, kwargs, words):
    with pytest.raises(MeshError, match="packing_radius") as err:
        fill_solid(cube, 0.001, "simple_cubic", contact_radius=0.0011, **kwargs)
    assert words in str(err.value)
