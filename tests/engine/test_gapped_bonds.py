"""Bonded pairs with a gap (EDEM bodies packed at the contact radius Rc > R) against closed-form and
solve_ivp answers: the bond alone holds the pair at its formation distance 2 Rc; Hertz-Mindlin acts only
once the physical spheres (radius R) overlap, and then on top of the bond; a broken bond leaves a pair
that only collides, and never pulls."""

import math

import numpy as np
import pytest
from engine_scenes import SOFT
from scipy.integrate import solve_ivp

from workbench.engine import EngineOptions, SceneBuilder, Simulation
from workbench.engine.timestep import hertz_contact

R, RC = 1e-3, 1.1e-3  # physical and contact radius (m)
S0 = 2 * RC  # centre distance at formation (m)
GAP = S0 - 2 * R  # gap between the physical surfaces at formation (m)
MASS = SOFT["density"] * 4 / 3 * math.pi * R**3
M_STAR = MASS / 2
INERTIA = 0.4 * MASS * R**2
NU = SOFT["poisson_ratio"]
E_STAR = 1 / (2 * (1 - NU**2) / (2 * SOFT["shear_modulus"] * (1 + NU)))  # same material both sides
R_STAR = R / 2
KN, KT, RB = 1e9, 1e9, 0.5e-3  # N/m^3, N/m^3, m
AREA = math.pi * RB**2
KA = KN * AREA  # axial bond stiffness (N/m)
OMEGA = math.sqrt(KA / M_STAR)  # axial bond frequency (rad/s)
PERIOD = 2 * math.pi / OMEGA  # 0.32 ms
UNBREAKABLE = (1e12, 1e12)


def _pair(device, dt, velocity, angular_velocity=None, restitution=1.0, strength=UNBREAKABLE, skin=None):
    """Spheres of radius R at x = -Rc and +Rc, bonded at formation; no gravity, no walls, no friction."""
    b = SceneBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material("m", **SOFT)
    b.set_interaction(m, m, restitution=restitution, static_friction=0.0)
    b.add_spheres([[-RC, 0, 0], [RC, 0, 0]], R, m, velocity=velocity, angular_velocity=angular_velocity)
    b.add_bonds([[0, 1]], KN, KT, strength[0], strength[1], RB)
    return Simulation(b.finalize(device, EngineOptions(time_step=dt, neighbor_skin=skin)))


def _axial(u0):
    """Velocities (2, 3) m/s giving the relative axial velocity u0 = v_1 - v_0 (< 0: approach)."""
    return [[-u0 / 2, 0.0, 0.0], [u0 / 2, 0.0, 0.0]]


def _record(tr, steps):
    """Positions and velocities (steps + 1, 2, 3), angular velocities likewise, and bond intact (steps + 1,)
    after 0 .. steps steps of the trace's simulation, as the trace reads them."""
    tr.output()
    for _ in range(steps):
        tr.step()
    d = tr.read()
    return d.position, d.velocity, d.angular_velocity, d.bond_intact[:, 0]


def _bond_only(u0, dt, k):
    """The engine's scheme on the bond spring alone, in closed form: separation (m) and relative velocity
    (m/s) after k steps (array) of a pair formed at S0 with relative axial velocity u0.

    The incremental bond force after step k is -k_n A e_k with e_k = s_k - S0 + u0 dt (the formation
    step's motion counts), and semi-implicit Euler maps (e, u) like a harmonic oscillator: a rotation by
    theta = 2 asin(omega dt / 2) per step, so e_k = u0 dt sin((k + 1) theta) / sin(theta) and
    u_k = u0 cos((k + 1/2) theta) / cos(theta / 2)."""
    theta = 2 * math.asin(OMEGA * dt / 2)
    e = u0 * dt * np.sin((k + 1) * theta) / math.sin(theta)
    return S0 + e - u0 * dt, u0 * np.cos((k + 0.5) * theta) / math.cos(theta / 2)


def _hertz(d, d_rate, restitution):
    """EDEM's Hertz normal force (N) at overlap d (m) and overlap rate d_rate (m/s) between the two
    spheres: 4/3 E* sqrt(R*) d^1.5 + 2 sqrt(5/6) beta sqrt(S_n m*) d_rate, S_n = 2 E* sqrt(R* d)."""
    if d <= 0.0:
        return 0.0
    ln_e = math.log(restitution)
    beta = abs(ln_e) / math.sqrt(ln_e**2 + math.pi**2)
    s_n = 2 * E_STAR * math.sqrt(R_STAR * d)
    return (
        4 / 3 * E_STAR * math.sqrt(R_STAR) * d**1.5
        + 2 * math.sqrt(5 / 6) * beta * math.sqrt(s_n * M_STAR) * d_rate
    )


def test_gapped_pair_oscillates_on_the_bond_alone(device, trace):
    # amplitude 0.8 of the gap: the pair swings to within 0.2 GAP of touching, never closer
    u0 = -0.8 * GAP * OMEGA
    steps_per_period = 400
    dt = PERIOD / steps_per_period
    h = OMEGA * dt
    sim = _pair(device, dt, _axial(u0))
    assert sim.nbr_count.numpy()[0] == 1  # the pair is in the Verlet list: Hertz is evaluated, and is zero
    tr = trace(sim)
    x, v, _, intact = _record(tr, 4 * steps_per_period)
    sep, u = x[:, 1, 0] - x[:, 0, 0], v[:, 1, 0] - v[:, 0, 0]
    amplitude = abs(u0) / OMEGA
    assert intact.all() and sep.min() > 2 * R + 0.19 * GAP
    # no force but the bond's: the engine follows the scheme's closed form to rounding (2e-14 of it here)
    k = np.arange(len(sep))
    s_ref, u_ref = _bond_only(u0, dt, k)
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        np.testing.assert_allclose(sep, s_ref, rtol=0, atol=1e-9 * amplitude)
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-9 * abs(u0))
    # against the continuous spring (h = omega dt): the scheme's period 2 pi dt / theta is shorter by
    # h^2 / 24 and its amplitude v0 dt / sin(theta) larger by h^2 / 8; sampled extremes miss by <= h^2 / 8
    c = sep - (S0 - u0 * dt)  # the bond holds the pair at its formation distance, shifted by u0 dt
    i = np.where((c[:-1] < 0) & (c[1:] >= 0))[0]
    t_up = (i + c[i] / (c[i] - c[i + 1])) * dt
    assert len(t_up) >= 3
    assert np.diff(t_up).mean() == pytest.approx(PERIOD, rel=h**2 / 12)
    assert (sep.max() - sep.min()) / 2 == pytest.approx(amplitude, rel=h**2 / 4)
    assert (sep.max() + sep.min()) / 2 == pytest.approx(S0 - u0 * dt, abs=h**2 / 4 * amplitude)


def _ode_bonded_hertz(u0, restitution, rest, t_end):
    """Independent integration (solve_ivp) of m* s'' = -k_n A (s - rest) - F_H(2R - s, -s') for the
    separation s (m): the bond spring about ``rest`` (m) plus the damped Hertz force where the physical
    spheres overlap. Returns the dense solution and the first closest approach (time s, separation m)."""

    def rhs(t, y):
        s, ds = y
        return [ds, (-KA * (s - rest) + _hertz(2 * R - s, -ds, restitution)) / M_STAR]

    def turning(t, y):
        return y[1]

    turning.direction = 1
    sol = solve_ivp(
        rhs,
        (0, t_end),
        [S0, u0],
        events=turning,
        dense_output=True,
        rtol=1e-11,
        atol=1e-16,
        max_step=PERIOD / 2000,
    )
    return sol.sol, sol.t_events[0][0], sol.y_events[0][0][0]


def _stiffest_step(d_max, dt):
    """(omega_c dt)^2 with omega_c^2 = (k_n A + S_n(d_max)) / m*, the stiffest the pair gets at the
    peak overlap d_max (m): the scale of the scheme's second-order error in the contact."""
    s_n = 2 * E_STAR * math.sqrt(R_STAR * d_max)
    return (KA + s_n) / M_STAR * dt**2


@pytest.mark.parametrize("skin", [None, 0.15 * R], ids=["in-list", "found-by-rebuild"])
def test_gap_closes_and_hertz_adds_to_the_bond(device, trace, skin):
    # the bond alone would swing 1.3 gaps (v0 / omega = 0.26 mm) and overlap the spheres by 58 um
    u0 = -5.0
    steps_per_period = 1000
    dt = PERIOD / steps_per_period
    sim = _pair(device, dt, _axial(u0), restitution=1.0, skin=skin)
    # skin 0.15 R < gap 0.2 R: the pair starts outside the Verlet list; a rebuild must find it in time
    assert sim.nbr_count.numpy()[0] == (1 if skin is None else 0)
    steps = int(1.25 * steps_per_period)  # two contacts
    tr = trace(sim)
    x, _, _, intact = _record(tr, steps)
    sep = x[:, 1, 0] - x[:, 0, 0]
    t = np.arange(steps + 1) * dt
    assert intact.all()
    # until the physical spheres touch the motion is the bond's, to rounding, and the gap closes at the
    # step the closed form says; that is within 2 steps of the continuous spring's asin(gap omega / v0) /
    # omega (1 for sampling, |u0| dt / |s'| - dt = 0.6 for the formation step's shift of the rest length)
    k_c = int(np.argmax(sep < 2 * R))
    s_bond, _ = _bond_only(u0, dt, np.arange(steps + 1))
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        np.testing.assert_allclose(sep[: k_c + 1], s_bond[: k_c + 1], rtol=0, atol=1e-9 * GAP)
        assert k_c == int(np.argmax(s_bond < 2 * R))
    t_close = math.asin(GAP * OMEGA / abs(u0)) / OMEGA
    assert 0.0 <= k_c * dt - t_close <= 2 * dt
    # then Hertz adds to the bond: the engine follows m* s'' = -k_n A (s - rest) - F_H(2R - s), with the
    # incremental bond's rest length S0 - u0 dt (the formation step counts: ignoring it would cost 0.7
    # |u0| dt = 1.1 um, twenty times the tolerance); semi-implicit Euler without damping is second order
    # (leapfrog): error ~ (omega_c dt)^2 of the excursion, omega_c the stiffest frequency (2.5 omega)
    ode, t_min, s_min = _ode_bonded_hertz(u0, 1.0, S0 - u0 * dt, t[-1])
    d_max = 2 * R - s_min
    tol = _stiffest_step(d_max, dt)
    excursion = S0 - s_min
    assert np.abs(sep - ode(t)[0]).max() <= tol * excursion
    # first closest approach: sampled within dt / 2 of the turning point, so the peak overlap is missed by
    # at most a_max dt^2 / 8 on top of the trajectory tolerance
    first = t < PERIOD / 2
    k_min = int(np.argmin(sep[first]))
    a_max = abs(-KA * (s_min - S0) + _hertz(d_max, 0.0, 1.0)) / M_STAR
    assert 2 * R - sep[k_min] == pytest.approx(d_max, abs=tol * excursion + a_max * dt**2 / 8)
    assert abs(k_min * dt - t_min) <= dt
    # the contrast with the bond alone (turning at T / 4 with the overlap v0 / omega - gap): Hertz
    # stiffens the pair, so it turns 12 % earlier and overlaps 23 % less
    assert k_min * dt < 0.9 * PERIOD / 4
    assert 2 * R - sep[k_min] < 0.8 * (abs(u0) / OMEGA - GAP)
    # ... and after the rebound the gap opens and the pair swings on the bond alone again
    assert sep[first].max() > 2 * R and sep[k_min:].max() > S0


def test_damped_contact_on_a_bond_converges_to_the_ode(device, trace):
    # restitution 0.5: the contact damping is evaluated with the step-start velocity, half a step old, so
    # the scheme is first order (like the formation step's offset u0 dt); runs at dt and dt / 2 must then
    # halve the error, and their Richardson extrapolate 2 s(dt / 2) - s(dt) removes both first-order terms
    # and must agree with the ODE (rest length S0) to second order, a few (omega_c dt)^2 of the excursion
    u0, e = -5.0, 0.5
    steps_per_period = 1000
    dt = PERIOD / steps_per_period
    steps = int(0.6 * steps_per_period)  # the first contact and the swing back on the bond
    runs = []
    for refine in (1, 2):
        sim = _pair(device, dt / refine, _axial(u0), restitution=e)
        tr = trace(sim)
        x, _, _, _ = _record(tr, refine * steps)
        runs.append((x[:, 1, 0] - x[:, 0, 0])[::refine])
    t = np.arange(steps + 1) * dt
    ode, _, s_min = _ode_bonded_hertz(u0, e, S0, t[-1])
    ref = ode(t)[0]
    err = [np.abs(s - ref).max() for s in runs]
    # the formation step shifts the rest length by |u0| dt, which moves the swing by up to 2 |u0| dt
    assert err[0] <= 3 * abs(u0) * dt
    assert err[1] / err[0] == pytest.approx(0.5, abs=0.1)
    richardson = 2 * runs[1] - runs[0]
    assert np.abs(richardson - ref).max() <= 3 * _stiffest_step(2 * R - s_min, dt) * (S0 - s_min)
    # the damping bites: the peak overlap is below the undamped pair's
    _, _, s_min_elastic = _ode_bonded_hertz(u0, 1.0, S0, t[-1])
    assert 2 * R - richardson.min() < 0.9 * (2 * R - s_min_elastic)


def _ode_restitution(v_in, restitution):
    """Independent integration (solve_ivp) of m* d'' = -F_H(d, d') for a pair meeting at the closing
    speed v_in (m/s) with no bond: the rebound speed over v_in."""

    def rhs(t, y):
        return [y[1], -_hertz(max(y[0], 0.0), y[1], restitution) / M_STAR]

    def apart(t, y):
        return y[0]

    apart.terminal, apart.direction = True, -1
    sol = solve_ivp(rhs, (0, 1.0), [1e-15, v_in], events=apart, rtol=1e-10, atol=1e-16, max_step=1e-7)
    return -sol.y_events[0][0][1] / v_in


def test_broken_bond_leaves_a_pure_hertz_collision(device, trace):
    # the pair approaches at 1 m/s while the spheres spin in opposite senses about z: the spins put no
    # shear on the bond (equal arms) and no force on the centres, but bend it, and with sigma_c = 10 kPa
    # it breaks after about 10 us, having closed 5 % of the gap
    v0, spin, e = 1.0, 2000.0, 0.5
    t_c, _, _ = hertz_contact(M_STAR, R_STAR, E_STAR, v0)
    dt = t_c / 400
    sim = _pair(
        device,
        dt,
        _axial(-v0),
        angular_velocity=[[0, 0, -spin], [0, 0, spin]],
        restitution=e,
        strength=(1e4, 1e12),
    )
    steps = int((GAP / v0 + 1.2 * t_c + 2 * GAP / (e * v0)) / dt)  # closing, contact, past S0 + GAP / 2
    tr = trace(sim)
    x, v, w, intact = _record(tr, steps)
    sep, u = x[:, 1, 0] - x[:, 0, 0], v[:, 1, 0] - v[:, 0, 0]
    k_b = int(np.argmin(intact))
    assert k_b > 0 and not intact[k_b:].any()  # broken for good
    k_c = int(np.argmax(sep < 2 * R))  # first overlap of the physical spheres
    k_e = k_c + int(np.argmax(sep[k_c:] >= 2 * R))  # and the contact's end
    assert 0 < k_b < k_c < k_e < steps and sep[k_b] > 2 * R + 0.9 * GAP
    # nothing acts between the break and the contact, nor after it: velocities and spins stay exactly
    v_in, v_out = -u[k_b], u[k_e]
    np.testing.assert_allclose(u[k_b : k_c + 1], -v_in, rtol=1e-13)
    np.testing.assert_allclose(u[k_e:], v_out, rtol=1e-13)
    np.testing.assert_allclose(w[k_b:], np.broadcast_to(w[k_b], w[k_b:].shape), rtol=1e-13)
    assert np.abs(x[:, :, 1:]).max() == 0.0  # and nothing leaves the axis
    # the collision is pure Hertz-Mindlin: the rebound matches the ODE to the first-order error of the
    # scheme at dt = t_c / 400 (0.25 %; allowed 4x), and EDEM's beta honours e
    reference = _ode_restitution(v_in, e)
    assert v_out / v_in == pytest.approx(reference, rel=0.01)
    assert reference == pytest.approx(e, rel=1e-3)
    # no tensile pull when apart: the pair flies on past the formation distance at constant speed
    assert sep[-1] > S0 + GAP / 2
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        np.testing.assert_allclose(sep[k_e:], sep[k_e] + v_out * dt * np.arange(steps + 1 - k_e), rtol=1e-12)
    assert np.all(sim.bond_state.numpy()[0] == 0.0)


def test_tensile_break_of_a_gapped_pair_then_free_flight(device, trace):
    # the pair separates at 0.5 m/s; the bond stretches until k_n u = sigma_c, set at half the amplitude
    # v0 / omega, so it breaks at omega t = 30 degrees, and the pair then flies apart at constant speed
    v0 = 0.5
    stretch = 0.5 * v0 / OMEGA
    steps_per_period = 1000
    dt = PERIOD / steps_per_period
    h = OMEGA * dt
    sim = _pair(device, dt, _axial(v0), strength=(KN * stretch, 1e12))
    steps = 2 * steps_per_period
    tr = trace(sim)
    x, v, w, intact = _record(tr, steps)
    sep, u = x[:, 1, 0] - x[:, 0, 0], v[:, 1, 0] - v[:, 0, 0]
    k_b = int(np.argmin(intact))
    assert k_b > 0 and not intact[k_b:].any()
    # step k_b - 1 broke the bond; up to its start the bond is the spring of the closed form, and it
    # breaks within a step of the continuous asin(1/2) / omega
    s_bond, u_bond = _bond_only(v0, dt, np.arange(steps + 1))
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        np.testing.assert_allclose(sep[:k_b], s_bond[:k_b], rtol=0, atol=1e-9 * stretch)
    t_b = math.asin(OMEGA * stretch / v0) / OMEGA
    assert abs((k_b - 1) * dt - t_b) <= dt
    # exactly: at the first step whose bond stretch s - S0 + v0 dt (the closed form's e) exceeds sigma_c / k_n
    assert k_b - 1 == int(np.argmax(s_bond - S0 + v0 * dt > stretch))
    # the breaking step carries no load, so the pair keeps the velocity it had at the start of that step
    v_after = u[k_b]
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        assert v_after == pytest.approx(u_bond[k_b - 1], rel=1e-12)
    # energy: v0^2 - omega^2 stretch^2 = v_after^2, to the velocity change of one step, omega^2 stretch dt
    # (the break is quantised to a step), and the scheme's O(h^2)
    assert v_after == pytest.approx(
        math.sqrt(v0**2 - (OMEGA * stretch) ** 2), abs=OMEGA**2 * stretch * dt + h**2 * v0
    )
    # then no force at all while the physical spheres are apart: constant velocity, straight-line flight
    np.testing.assert_allclose(u[k_b:], v_after, rtol=1e-13)
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        flight = sep[k_b] + v_after * dt * np.arange(steps + 1 - k_b)
        np.testing.assert_allclose(sep[k_b:], flight, rtol=1e-12)
    assert sep[-1] - S0 > 10 * v0 / OMEGA  # far beyond where the bond would have turned the pair back
    assert np.abs(w).max() == 0.0


def test_gapped_shear_mode_turns_on_the_bond_lever_arm(device, trace):
    # equal and opposite transverse velocities +-v y with both spins -m a v / I about z (zero angular
    # momentum, so no rigid rotation) excite the bond's shear mode alone. The shear spring acts at the
    # contact point, a = Rc from each centre (half the centre distance, not R), and turns the spheres:
    # with Y = y_1 - y_0 and L = m a Y' + I (w_0 + w_1) = 0, the shear displacement is Y (1 + m a^2 / I),
    # so Y'' = -omega_s^2 Y with omega_s^2 = 2 k_t A (1 / m + a^2 / I), and Y = 2 v / omega_s sin(omega_s t).
    v, a = 0.01, RC  # m/s (amplitude 0.5 um: the line of centres turns by 2e-4 rad), lever arm (m)
    omega_s = math.sqrt(2 * KT * AREA * (1 / MASS + a**2 / INERTIA))
    period_s = 2 * math.pi / omega_s
    # an arm of R would give a 7 % longer period
    assert math.sqrt(2 * KT * AREA * (1 / MASS + R**2 / INERTIA)) < 0.94 * omega_s
    steps_per_period = 400
    dt = period_s / steps_per_period
    h = omega_s * dt
    w0 = -MASS * a * v / INERTIA
    sim = _pair(device, dt, [[0, -v, 0], [0, v, 0]], angular_velocity=[[0, 0, w0], [0, 0, w0]])
    tr = trace(sim)
    x, vel, w, intact = _record(tr, 3 * steps_per_period)
    y = x[:, 1, 1] - x[:, 0, 1]
    assert intact.all()
    # the bending mode (w_1 - w_0) stays unexcited
    np.testing.assert_allclose(w[:, 1, 2], w[:, 0, 2], rtol=1e-9)
    # the scheme's period is short by h^2 / 24 and its amplitude long by h^2 / 8 (as for the axial
    # spring); the geometric terms are (2e-4)^2 and smaller
    i = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    t_up = (i + y[i] / (y[i] - y[i + 1])) * dt
    assert len(t_up) >= 2
    assert np.diff(t_up).mean() == pytest.approx(period_s, rel=h**2 / 12)
    assert (y.max() - y.min()) / 2 == pytest.approx(2 * v / omega_s, rel=h**2 / 4)
    # the shear force and its moments about the centres conserve angular momentum, and semi-implicit
    # Euler keeps sum(m x_k x v_k) + I w_k exactly (x_{k+1} x v_{k+1} = x_k x v_{k+1}): zero to rounding
    orbital = MASS * (x[:, :, 0] * vel[:, :, 1] - x[:, :, 1] * vel[:, :, 0]).sum(axis=1)
    lz = orbital + INERTIA * w[:, :, 2].sum(axis=1)
    if tr.exact:  # to the scheme's rounding: the engine's own state only
        assert np.abs(lz).max() <= 1e-9 * MASS * a * v
