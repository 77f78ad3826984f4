"""Impact studies build the pot with the card's particle model unless the study says otherwise."""

from __future__ import annotations

import numpy as np
from conftest import small_study

from workbench.impact import parse_study
from workbench.impact.condition import Condition, prepare


def _prepared(**pot):
    study = parse_study(small_study(pot={"particle_radius_mm": 2.5, **pot}))
    cond = Condition("plate", 150.0, None, 0.0, (0.0, 0.0), 0.0, 0)
    return prepare(study.parts[0], study.pot, study.simulation, cond)


def test_the_card_particle_model_is_the_default():
    # sunflower-pot-50 (3.0.0, with 2.0.0's particle model) is gapped with contact radius 1.1 x the
    # particle radius: at R = 2.5 mm the lattice is packed at 2.75 mm, so bonded neighbours sit 5.5 mm
    # apart with physical gaps of 0.5 mm
    pc = _prepared()
    assert pc.drop.assembly == "gapped"
    assert pc.drop.contact_radius == 1.1 * pc.drop.particle_radius
    assert np.all(pc.radius == 2.5e-3)
    i, j = pc.bond_pairs[0]
    assert abs(np.linalg.norm(pc.body_position[i] - pc.body_position[j]) - 5.5e-3) < 1e-12


def test_the_study_may_choose_the_touching_assembly():
    pc = _prepared(assembly="touching")
    assert pc.drop.assembly == "touching"
    i, j = pc.bond_pairs[0]
    assert abs(np.linalg.norm(pc.body_position[i] - pc.body_position[j]) - 5.0e-3) < 1e-12
