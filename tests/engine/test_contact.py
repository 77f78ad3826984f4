"""Contact law against closed-form and independently computed answers (one sphere, CPU and CUDA)."""

import math

import numpy as np
import pytest
from engine_scenes import SOFT, sphere_on_wall, until_separated
from scipy.integrate import solve_ivp

from workbench.engine import EngineOptions, SceneBuilder, Simulation
from workbench.engine.timestep import hertz_contact

R = 1e-3
MASS = SOFT["density"] * 4 / 3 * math.pi * R**3
E = 2 * SOFT["shear_modulus"] * (1 + SOFT["poisson_ratio"])
E_STAR_WALL = 1 / (2 * (1 - SOFT["poisson_ratio"] ** 2) / E)  # sphere and wall of the same material


def test_free_fall_matches_semi_implicit_euler_and_parabola(device):
    b = SceneBuilder(gravity=(0.0, 0.0, -9.81))
    m = b.add_material("m", **SOFT)
    b.set_interaction(m, m, restitution=0.5, static_friction=0.5)
    b.add_spheres([[0.0, 0.0, 1.0]], R, m, velocity=[[0.2, 0.0, 1.0]])
    sim = Simulation(b.finalize(device, EngineOptions(time_step=1e-4)))
    frames = sim.run(0.1, 0.05)
    n, dt = sim.step_count, sim.time_step
    t = n * dt
    z = frames[-1].particle_position[0]
    # semi-implicit Euler: v_k = v0 + g k dt, x_n = x0 + v0 t + g dt^2 n (n + 1) / 2, exactly
    assert z[2] == pytest.approx(1.0 + 1.0 * t - 9.81 * dt**2 * n * (n + 1) / 2, rel=1e-12)
    assert z[0] == pytest.approx(0.2 * t, rel=1e-12)
    # it departs from the parabola by g dt t / 2 (first order), here 5e-5 m
    assert abs(z[2] - (1.0 + t - 0.5 * 9.81 * t**2)) <= 0.5 * 9.81 * dt * t * (1 + 1e-9)
    assert frames[-1].particle_velocity[0, 2] == pytest.approx(1.0 - 9.81 * t, rel=1e-12)


def _record_impact(tr, steps):
    for _ in range(steps):
        tr.step()
    d = tr.read()
    return np.linalg.norm(d.wall_force[:, 0], axis=1), d.position[:, 0, 2], d


def test_elastic_hertz_impact_on_plane(device, trace):
    v = 1.0
    t_c, delta, f_max = hertz_contact(MASS, R, E_STAR_WALL, v)
    dt = t_c / 500  # contact time resolved to 0.2 %, peak force and overlap sampled to ~(pi/500)^2
    sim = sphere_on_wall(device, (0.0, 0.0, -v), height=R, time_step=dt)
    force, z, d = _record_impact(trace(sim), 700)
    in_contact = force > 0
    assert in_contact.sum() * dt == pytest.approx(t_c, rel=0.01)
    assert force.max() == pytest.approx(f_max, rel=0.01)
    assert (R - z.min()) == pytest.approx(delta, rel=0.01)
    # elastic: the rebound speed equals the impact speed (energy error of the symplectic scheme is O(dt^2))
    assert d.velocity[-1, 0, 2] == pytest.approx(v, rel=1e-3)


def test_elastic_hertz_impact_sphere_sphere(device, trace):
    v = 1.0  # closing speed
    e_star = 1 / (2 * (1 - SOFT["poisson_ratio"] ** 2) / E)
    t_c, delta, f_max = hertz_contact(MASS / 2, R / 2, e_star, v)
    dt = t_c / 500
    b = SceneBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material("m", **SOFT)
    b.set_interaction(m, m, restitution=1.0, static_friction=0.0)
    b.add_spheres([[-R, 0, 0], [R, 0, 0]], R, m, velocity=[[v / 2, 0, 0], [-v / 2, 0, 0]])
    tr = trace(Simulation(b.finalize(device, EngineOptions(time_step=dt))))
    tr.output()
    for _ in range(700):
        tr.step()
    d = tr.read()
    force = -MASS * np.diff(d.velocity[:, 0, 0]) / dt  # F = m dv/dt of sphere 0
    gap = d.position[1:, 1, 0] - d.position[1:, 0, 0]
    if tr.exact:  # a per-step velocity difference (1.6 mm/s at the peak) is below a stored file's step
        assert (force > 0).sum() * dt == pytest.approx(t_c, rel=0.01)
        assert force.max() == pytest.approx(f_max, rel=0.01)
    assert (2 * R - gap.min()) == pytest.approx(delta, rel=0.01)
    assert d.velocity[-1, :, 0] == pytest.approx([-v / 2, v / 2], rel=1e-3)


def _ode_restitution(e, no_attraction, v0=1.0):
    """Independent integration of the same damped Hertz law for a sphere on a rigid plane."""
    ln_e = math.log(e)
    beta = abs(ln_e) / math.sqrt(ln_e**2 + math.pi**2)
    k = 4 / 3 * E_STAR_WALL * math.sqrt(R)

    def rhs(t, y):
        d, ddot = y
        d_pos = max(d, 0.0)
        s_n = 2 * E_STAR_WALL * math.sqrt(R * d_pos)
        f = k * d_pos**1.5 + 2 * math.sqrt(5 / 6) * beta * math.sqrt(s_n * MASS) * ddot
        if no_attraction:
            f = max(f, 0.0)
        return [ddot, -f / MASS]

    def left(t, y):
        return y[0]

    left.terminal, left.direction = True, -1
    sol = solve_ivp(rhs, (0, 1.0), [1e-15, v0], events=left, rtol=1e-10, atol=1e-16, max_step=1e-6)
    return -sol.y_events[0][0][1] / v0


E_VALUES = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]


@pytest.mark.parametrize("damping", ["edem", "no_attraction"])
def test_realised_restitution_matches_ode(device, damping, trace):
    t_c, _, _ = hertz_contact(MASS, R, E_STAR_WALL, 1.0)
    dt = t_c / 400
    realised, reference = [], []
    for e in E_VALUES:
        sim = sphere_on_wall(device, (0.0, 0.0, -1.0), restitution=e, height=R, time_step=dt, damping=damping)
        tr = trace(sim)
        until_separated(sim, 20 * t_c)
        tr.output()
        realised.append(tr.read().velocity[-1, 0, 2])
        reference.append(_ode_restitution(e, damping == "no_attraction"))
    # first-order integrator: error O(dt / t_c) = 1/400 of the rebound speed; allow 4x that
    np.testing.assert_allclose(realised, reference, rtol=0.01, atol=0.0)
    if damping == "edem":
        # EDEM's beta honours the input restitution when the force may turn attractive (to ~1e-3 of e)
        np.testing.assert_allclose(reference, E_VALUES, rtol=0.02)
    else:
        # clipping the attraction can only raise the rebound
        assert all(r > e for r, e in zip(reference, E_VALUES, strict=True))


def test_oblique_impact_gross_sliding_matches_impulse_theory(device, trace):
    vt, vn, mu = 1.0, 0.5, 0.2
    stiff = dict(SOFT, shear_modulus=1e9)  # overlap 0.3 % of R, so the lever arm is R to that accuracy
    e_star = 1 / (2 * (1 - stiff["poisson_ratio"] ** 2) / (2 * stiff["shear_modulus"] * 1.3))
    t_c, _, _ = hertz_contact(MASS, R, e_star, vn)
    sim = sphere_on_wall(
        device,
        (vt, 0.0, -vn),
        restitution=0.5,
        friction=mu,
        material=stiff,
        height=R,
        time_step=t_c / 400,
        damping="no_attraction",
    )
    assert vt > 3.5 * mu * (1 + 0.5) * vn * 1.2  # gross sliding throughout the contact
    tr = trace(sim)
    until_separated(sim, 20 * t_c)
    tr.output()
    d = tr.read()
    v, w = d.velocity[-1, 0], d.angular_velocity[-1, 0]
    e_r = v[2] / vn  # realised normal restitution; tangential impulse = mu x normal impulse
    assert v[0] == pytest.approx(vt - mu * (1 + e_r) * vn, rel=0.005)
    # angular impulse J_t R / I with I = 2/5 m R^2; arm R - delta, delta / R ~ 0.3 %
    assert w[1] == pytest.approx(2.5 * mu * (1 + e_r) * vn / R, rel=0.01)
    assert abs(v[1]) < 1e-12 and abs(w[0]) < 1e-9 and abs(w[2]) < 1e-9


def _resting_height():
    delta0 = (3 * MASS * 9.81 / (4 * E_STAR_WALL * math.sqrt(R))) ** (2 / 3)
    return R - delta0


def test_sliding_sphere_ends_rolling_at_five_sevenths(device, trace):
    v0, mu = 0.1, 0.3
    sim = sphere_on_wall(
        device,
        (v0, 0.0, 0.0),
        restitution=0.5,
        friction=mu,
        gravity=(0, 0, -9.81),
        height=_resting_height(),
        rolling="none",
    )
    t_roll = 2 * v0 / (7 * mu * 9.81)  # 9.7 ms
    tr = trace(sim)
    tr.run(1.5 * t_roll, t_roll)
    d = tr.read()
    v, w = d.velocity[-1, 0, 0], d.angular_velocity[-1, 0, 1]
    # after the stick transition the tangential spring rings at ~1e-3 of v0 (damped with e = 0.5)
    assert v == pytest.approx(5 / 7 * v0, rel=0.005)
    assert w * R == pytest.approx(v, rel=0.005)


@pytest.mark.parametrize("rolling", ["edem", "rvd"])
def test_rolling_friction_constant_deceleration(device, rolling, trace):
    v0, mu_r = 0.1, 0.05
    sim = sphere_on_wall(
        device,
        (v0, 0.0, 0.0),
        restitution=0.5,
        friction=0.5,
        rolling_friction=mu_r,
        angular_velocity=(0.0, v0 / R, 0.0),
        gravity=(0, 0, -9.81),
        height=_resting_height(),
        rolling=rolling,
    )
    tr = trace(sim)
    tr.run(0.002, 0.002)  # outputs at 0 and t1
    tr.run(0.01, 0.01)  # at t1 again and t2
    d = tr.read()
    t1, v1 = d.time[1], d.velocity[1, 0, 0]
    t2, v2 = d.time[-1], d.velocity[-1, 0, 0]
    # torque mu_r F_n R on a sphere rolling without slip: a = mu_r g R^2 / (R^2 + I/m) = 5/7 mu_r g
    # (R* = R for a wall, so RVD gives the same); the arm R - delta differs from R by 2e-4
    assert (v1 - v2) / (t2 - t1) == pytest.approx(5 / 7 * mu_r * 9.81, rel=0.01)
    assert d.angular_velocity[-1, 0, 1] * R == pytest.approx(v2, rel=0.005)


@pytest.mark.parametrize("rolling", ["edem"])
def test_rolling_resistance_holds_a_sphere_on_a_slope_below_its_angle_at_any_time_step(device, rolling):
    """tan(theta) = mu_r / 2 < mu_r: the contact torque m g sin(theta) R stays below the rolling resistance
    mu_r m g cos(theta) R, so the sphere must stay at rest, at either time step (the drop-level check of
    the time step is tests/drop/test_rolling_time_step.py)."""
    mu_r = 0.1
    theta = math.atan(0.5 * mu_r)
    g = (9.81 * math.sin(theta), 0.0, -9.81 * math.cos(theta))
    travel = []
    for dt in (2e-7, 1e-6):
        sim = sphere_on_wall(
            device, (0.0, 0.0, 0.0), restitution=0.5, friction=0.9, rolling_friction=mu_r, gravity=g,
            height=_resting_height(), rolling=rolling, time_step=dt,
        )
        x0 = sim.frame().particle_position[0, 0]
        sim.run(0.02, 0.02, keep_frames=False)
        travel.append(sim.frame().particle_position[0, 0] - x0)
    # the tangential spring's elastic give, F_t / k_t with k_t = 8 G* sqrt(R* d) (~0.1 um here), is all
    # the sphere may move
    assert max(abs(x) for x in travel) < 0.5e-6
    assert travel[0] == pytest.approx(travel[1], abs=0.05e-6)
