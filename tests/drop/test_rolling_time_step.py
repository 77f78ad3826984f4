"""A random bonded pot's drop force does not depend on the time step through its rolling resistance.

Rolling resistance stiffens a random bonded pot (its spheres turn under load): applied against the old
spin, it let a sphere alternate and creep at a rate proportional to dt, which made the drop force fall
linearly with the step (a coarse random pot: 14.10 N at dt = 1 us, 10.44 N at 10 us). Applied against the
step's own spin it holds: the two steps below must agree to within the first-order error of the contact
integration (measured 0.4 % at R = 1.5 mm between 1 and 10 us).
"""

import pytest

from workbench.drop import DropConfig, run_drop

COARSE = dict(  # a gapped random pot packed below its contact radius, its near neighbours bonded
    card="sunflower-pot-50@3.0.0", packing="random", particle_radius_mm=2.5, contact_radius_mm=2.6625,
    packing_radius_mm=2.65, after_impact_ms=12.0, output_interval_ms=0.1,
)


def test_random_pot_force_is_the_same_at_a_tenth_of_the_step():
    fine, coarse = (
        run_drop(DropConfig(**COARSE, time_step_s=dt), progress=False).summary["peak_force_N"]["sampled"]
        for dt in (2e-6, 2e-5)
    )
    assert coarse == pytest.approx(fine, rel=0.02)
