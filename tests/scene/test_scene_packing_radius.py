"""A gapped scene body packed at bodies[i].packing_radius (between the physical and the contact radius)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from test_scene_bodies import BOX_SCENE, R

from workbench.scene import SpecError, parse_spec, resolve_scene


def _body(**fields):
    data = copy.deepcopy(BOX_SCENE)
    data["bodies"][0].update(fields)
    return data


def test_lattice_packed_at_the_packing_radius_bonds_within_the_contact_radius():
    # packed at 1.1 R = 2.75 mm (pitch 5.5 mm), contact radius 1.2 R: face neighbours 5.5 mm apart bond
    body = resolve_scene(
        parse_spec(_body(assembly="gapped", contact_radius=1.2 * R, packing_radius=1.1 * R))
    ).bodies[0]
    assert np.all(body.radii == R)
    d = np.linalg.norm(body.positions[body.bond_pairs[:, 0]] - body.positions[body.bond_pairs[:, 1]], axis=1)
    np.testing.assert_allclose(d, 2 * 1.1 * R, rtol=1e-12)


@pytest.mark.parametrize(
    "fields, words",
    [
        (dict(assembly="gapped", contact_radius=1.2 * R, packing_radius=1.3 * R), "allowed particle_radius"),
        (dict(contact_radius=1.2 * R, packing_radius=1.1 * R), "applies to assembly 'gapped' only"),
    ],
)
def test_bad_packing_radius_refused_naming_the_body_field(fields, words):
    with pytest.raises(SpecError, match=r"bodies\[0\]\.packing_radius") as err:
        resolve_scene(parse_spec(_body(**fields)))
    assert words in str(err.value)
