"""Parallel bonds against closed-form answers: axial oscillation, tensile and bending breakage, and a
bonded cantilever against Euler-Bernoulli beam theory."""

import math

import numpy as np
import pytest
from engine_scenes import SOFT

from workbench.engine import EngineOptions, SceneBuilder, Simulation

R = 1e-3
MASS = SOFT["density"] * 4 / 3 * math.pi * R**3
KN, KT, RB = 1e9, 1e9, 0.5e-3  # N/m^3, N/m^3, m
AREA, POLAR = math.pi * RB**2, math.pi * RB**4 / 2
BEND = POLAR / 2


def _pair(device, gap, velocity=None, angular_velocity=None, kinematic=None, strength=(1e9, 1e9), dt=None):
    """Two spheres on the x axis, centres 2R + gap apart, bonded; no gravity, no Hertz contact (gap > 0)."""
    b = SceneBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material("m", **SOFT)
    b.set_interaction(m, m, restitution=0.5, static_friction=0.5)
    x = R + gap / 2
    b.add_spheres(
        [[-x, 0, 0], [x, 0, 0]],
        R,
        m,
        velocity=velocity,
        angular_velocity=angular_velocity,
        kinematic=kinematic,
    )
    b.add_bonds([[0, 1]], KN, KT, strength[0], strength[1], RB)
    return Simulation(b.finalize(device, EngineOptions(time_step=dt)))


@pytest.mark.parametrize("gap", [0.2 * R, 1.0 * R])
def test_axial_oscillation_period(device, gap, trace):
    # gap 0.2 R: the pair is also in the Verlet list (skin 0.6 R); gap 1.0 R: it is beyond its reach
    sim = _pair(device, gap=gap, velocity=[[-1e-3, 0, 0], [1e-3, 0, 0]])
    assert (sim.nbr_count.numpy()[0] == 1) == (gap < 0.6 * R)
    period = 2 * math.pi * math.sqrt((MASS / 2) / (KN * AREA))
    assert sim.time_step <= period / 20  # the automatic step honours the bond period
    tr = trace(sim)
    for _ in range(int(3 * period / sim.time_step)):
        tr.step()
    p = tr.read().position
    sep = p[:, 1, 0] - p[:, 0, 0] - (2 * R + gap)
    # upward zero crossings of the stretch, interpolated linearly within a step
    k = np.where((sep[:-1] < 0) & (sep[1:] >= 0))[0]
    t = (k + sep[k] / (sep[k] - sep[k + 1])) * sim.time_step
    assert len(t) >= 2
    # semi-implicit Euler shifts the period by O((omega dt)^2) = (2 pi / 20)^2 / 24 = 0.4 % at most
    assert np.diff(t).mean() == pytest.approx(period, rel=0.005)
    # the amplitude is v_rel / omega for a linear spring k_n A (sampled ~100 times a period: 0.05 %)
    assert (sep.max() - sep.min()) / 2 == pytest.approx(2e-3 / (2 * math.pi / period), rel=0.005)


def test_tensile_break_at_sigma_c_area(device):
    sigma_c, v = 2e4, 0.01  # Pa, m/s pulling speed of each sphere
    dt = 1e-7
    sim = _pair(
        device,
        gap=0.1 * R,
        velocity=[[-v, 0, 0], [v, 0, 0]],
        kinematic=[True, True],
        strength=(sigma_c, 1e9),
        dt=dt,
    )
    # the bond force k_n A u reaches sigma_c A at the stretch u = sigma_c / k_n
    t_break = sigma_c / KN / (2 * v)
    steps = 0
    while sim.bond_intact.numpy()[0]:
        before = sim.bond_ratio.numpy()[0]
        sim.step()
        steps += 1
        assert steps < 2 * t_break / dt
    # the stress ratio grows by 2 v dt k_n / sigma_c = 1e-4 per step; breakage within one step of t_break
    assert abs(steps * dt - t_break) <= dt
    assert before == pytest.approx(1.0, abs=2e-4)


def test_bending_break_moment(device):
    sigma_c, w = 2e4, 1.0  # Pa; rad/s of each sphere, spinning in opposite senses about z
    dt = 1e-6
    sim = _pair(
        device,
        gap=0.1 * R,
        angular_velocity=[[0, 0, -w], [0, 0, w]],
        kinematic=[True, True],
        strength=(sigma_c, 1e9),
        dt=dt,
    )
    # opposite spins give no shear at the contact point; M_t = k_n I (2 w t) breaks at sigma_c I / R_B
    t_break = sigma_c / (KN * RB * 2 * w)
    steps = 0
    while sim.bond_intact.numpy()[0]:
        sim.step()
        steps += 1
        assert steps < 2 * t_break / dt
    assert abs(steps * dt - t_break) <= dt
    m_break = KN * BEND * 2 * w * (steps - 1) * dt
    assert m_break == pytest.approx(sigma_c * BEND / RB, rel=2 * dt / t_break)


def test_cantilever_tip_deflection_matches_beam_theory(device, trace):
    n_bonds, gap, force, rb = 4, 0.1 * R, 1e-4, R  # -, m, N at the tip, bond radius m
    length = 2 * R + gap  # bond length L (no Hertz contact): E_eff = k_n L, I = pi R_B^4 / 4
    inertia_b, area = math.pi * rb**4 / 4, math.pi * rb**2
    b = SceneBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material("m", **SOFT)
    b.set_interaction(m, m, restitution=0.5, static_friction=0.5)
    x = np.arange(n_bonds + 1) * length
    f = np.zeros((n_bonds + 1, 3))
    f[-1, 2] = force
    kin = np.zeros(n_bonds + 1, bool)
    kin[0] = True  # clamped base: position and rotation held
    b.add_spheres(np.stack([x, 0 * x, 0 * x], 1), R, m, kinematic=kin, force=f)
    b.add_bonds([[k, k + 1] for k in range(n_bonds)], KN, KT, 1e12, 1e12, rb)
    # quasi-static: Cundall local damping brings the undamped bonds to rest in a few periods
    sim = Simulation(b.finalize(device, EngineOptions(time_step=5e-6, local_damping=0.7)))
    span = n_bonds * length
    euler_bernoulli = force * span**3 / (3 * KN * length * inertia_b)
    # the same chain solved by hand: bond k carries the shear F and the moment F L (N - k - 1/2) at its
    # midpoint, so the relative rotation is F L (N - k - 1/2) / (k_n I) and the shear offset F / (k_t A);
    # deflection y_{k+1} - y_k = L (theta_k + theta_{k+1}) / 2 + F / (k_t A)
    theta = np.concatenate(
        [[0.0], np.cumsum(force * length * (n_bonds - np.arange(n_bonds) - 0.5) / (KN * inertia_b))]
    )
    discrete = float(np.sum(length * (theta[:-1] + theta[1:]) / 2) + n_bonds * force / (KT * area))
    # the hand solution departs from beam theory by the trapezoidal sum of the concave slope,
    # -1/(4 N^2), plus the shear term
    shear = n_bonds * force / (KT * area) / euler_bernoulli
    assert discrete / euler_bernoulli - 1 == pytest.approx(-1 / (4 * n_bonds**2) + shear, rel=1e-9)
    tr = trace(sim)
    for _ in range(40):
        tr.step(1000)
    tip = tr.read().position[:, -1, 2]
    # at rest to 1e-4 over the last 5000 steps; small-deflection (tip rotation ~1e-3 rad) beam: 0.5 %
    assert abs(tip[-1] - tip[-6]) < 1e-4 * abs(tip[-1])
    assert tip[-1] == pytest.approx(discrete, rel=0.005)
    assert tip[-1] == pytest.approx(euler_bernoulli, rel=abs(shear - 1 / (4 * n_bonds**2)) + 0.005)
