"""When a bonded body may continue as a rigid clump, and when the clump has come to rest.

Both are engine observers (``on_start(sim)``, ``on_output(frame)``) with a method for
``run(..., stop_when=...)``, and read only the ``Frame`` and the model, so they work on a
``Simulation`` and on a ``RigidClump`` alike:

``SwitchCriterion.ready()`` once, at every output over the last ``hold`` s (default 25 ms: longer
than the slowest swing of the default pot's internal kinetic energy after its landing, 21 ms from one
minimum to the next, so a window cannot slip between two maxima), the body

- vibrates little: the rms speed of its spheres relative to their best-fit rigid motion
  (``rigid_body.rigid_motion``: same momentum and angular momentum; sqrt(2 (E - E_rigid) / M)) is at
  most ``internal_speed`` (default 0.01 m/s). That kinetic energy is what the switch drops; with as
  much again in strain energy it could lift the mass centre by at most u^2 / g = 10 um, against the
  1.9 mm the default pot's mass centre must rise to tip over the edge of its narrow face (the bonded
  pot's lowest modes are lightly damped and need long to reach this level: docs/architecture.md,
  "Rigid clump (settling)");
- rests on something: the walls carry at least ``support`` x |F_ext| (default 0.5; F_ext the sum of
  its external forces, its weight). A clump's landing is a stiff body's: the member contacts damp
  with m* = the member's mass, as in the bonded engine, so the default pot's clump dropped flat at
  0.69 m/s leaves at 0.84 of it where the soft bonded pot rebounds at about 0.25; a body in flight
  (the pot's 24 mm rebound) must land bonded;
- is under no impact: its mass-centre acceleration |a| = |F_ext - sum of the wall forces| / M is at
  most ``contact_load`` x g (default 0.5, g = |F_ext| / M: resting, rocking or wedged between walls
  it is well below, the pot's landing loads it to tens of g);
- keeps its bonds' loads: no bond broke over the window, every bond's stress ratio
  max(sigma / sigma_c, tau / tau_c) stays at most ``bond_ratio`` (default 0.5: the clump cannot break
  a bond, so none may be near its strength) and changes over the window by at most ``bond_change``
  (default 0.02 of its strength: no load still moving through the body).

``RestCriterion.at_rest()`` once the body's mass-centre speed has stayed at most ``speed`` (default
2 mm/s) and its angular speed at most ``spin`` (default 0.1 rad/s) at every output over ``hold`` s
(default 50 ms: a body still tipping or sliding would leave those levels well within that time; over
it the pot's axis turns by at most 0.3 deg, a third of the 1 deg the impact study's ``settled`` allows).
``rest_time`` is the start of that window.
"""

from __future__ import annotations

import numpy as np

from workbench.engine.rigid_body import RigidMotion, rigid_motion

__all__ = [
    "SwitchCriterion",
    "RestCriterion",
    "QuietCriterion",
    "LandingCriterion",
    "body_motion",
    "rotation_angle",
]

INTERNAL_SPEED = 0.01
SUPPORT = 0.5
CONTACT_LOAD = 0.5
BOND_RATIO = 0.5
BOND_CHANGE = 0.02
SWITCH_HOLD = 0.025
REST_SPEED = 2e-3
REST_SPIN = 0.1
REST_HOLD = 0.05


def body_motion(frame, model, ids=None) -> RigidMotion:
    """The best-fit rigid motion (``rigid_body.RigidMotion``) of spheres ``ids`` (default all) in a
    ``Frame`` of a run of ``model``."""
    sel = slice(None) if ids is None else np.asarray(ids)
    return rigid_motion(
        frame.particle_position[sel],
        frame.particle_velocity[sel],
        frame.particle_angular_velocity[sel],
        model.particle_mass[sel],
        model.particle_radius[sel],
    )


def rotation_angle(reference, current, weights) -> float:
    """The angle (rad) of the proper rotation that best takes the points ``reference`` (n,3) onto
    ``current`` (n,3) about their ``weights``-weighted centroids (Kabsch, reflection removed)."""
    w = np.asarray(weights, dtype=np.float64) / float(np.sum(weights))
    a = np.asarray(reference, dtype=np.float64) - w @ reference
    b = np.asarray(current, dtype=np.float64) - w @ current
    u, _, vt = np.linalg.svd((a * w[:, None]).T @ b)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))


class _PoseReference:
    """The pose at the first output of a window: ``measure(x, centre)`` the best-fit rotation (rad) of
    the spheres ``x`` (n,3) from it and the distance (m) of the mass centre from its centre (the first
    call sets it); ``restart(x, centre)`` starts the next window from this pose."""

    def __init__(self):
        self.ref = None  # (positions, mass centre)

    def restart(self, x, centre) -> None:
        self.ref = (np.array(x, dtype=np.float64), centre)

    def measure(self, x, centre, mass) -> tuple[float, float]:
        if self.ref is None:
            self.restart(x, centre)
        ref, c0 = self.ref
        return rotation_angle(ref, x, mass), float(np.linalg.norm(centre - c0))


class _Window:
    """Outputs (time, ok) of a level test; ``held(hold)``: ok at every output of the last ``hold`` s."""

    def __init__(self):
        self.since = None  # time of the first output of the current unbroken run of ok outputs

    def add(self, time: float, ok: bool) -> None:
        if not ok:
            self.since = None
        elif self.since is None:
            self.since = time

    def held(self, now: float, hold: float) -> bool:
        return self.since is not None and now - self.since >= hold * (1.0 - 1e-9)


class SwitchCriterion:
    """Observer: ``ready()`` when the bonded body ``ids`` is quiet enough to become a rigid clump (see
    the module doc for the levels). ``last`` holds the latest output's readings: ``time`` s,
    ``internal_speed`` m/s, ``support`` (wall load / |F_ext|), ``acceleration_g`` (|a| / g),
    ``bond_ratio_max``, ``bond_change_max``
    (over the window so far) and ``bonds_broken`` (in the window)."""

    def __init__(
        self,
        ids=None,
        internal_speed: float = INTERNAL_SPEED,
        support: float = SUPPORT,
        contact_load: float = CONTACT_LOAD,
        bond_ratio: float = BOND_RATIO,
        bond_change: float = BOND_CHANGE,
        hold: float = SWITCH_HOLD,
    ):
        for name, value in (
            ("internal_speed", internal_speed),
            ("contact_load", contact_load),
            ("bond_ratio", bond_ratio),
            ("bond_change", bond_change),
        ):
            if not value > 0.0:
                raise ValueError(f"SwitchCriterion {name} must be > 0, got {value!r}")
        if not support >= 0.0:
            raise ValueError(f"SwitchCriterion support must be >= 0, got {support!r}")
        if not hold >= 0.0:
            raise ValueError(f"SwitchCriterion hold must be >= 0 s, got {hold!r}")
        self.ids = None if ids is None else np.asarray(ids)
        self.internal_speed, self.support, self.contact_load = internal_speed, support, contact_load
        self.bond_ratio, self.bond_change, self.hold = bond_ratio, bond_change, hold
        self.model = None
        self.last: dict = {}
        self._window = _Window()
        self._bonds = None  # per bond: lowest and highest stress ratio, intact at the window start
        self._now = -np.inf

    def on_start(self, sim) -> None:
        self.model = sim.model

    def _bond_readings(self, frame, quiet: bool) -> tuple[float, float, int]:
        """(largest ratio now, largest change over the window, bonds broken in the window)."""
        ratio, intact = frame.bond_stress_ratio, frame.bond_intact
        if not len(ratio):
            return 0.0, 0.0, 0
        if not quiet or self._bonds is None:
            self._bonds = (ratio.copy(), ratio.copy(), intact.copy())
        lo, hi, start = self._bonds
        np.minimum(lo, ratio, out=lo)
        np.maximum(hi, ratio, out=hi)
        live = intact
        change = float((hi - lo)[live].max(initial=0.0))
        return float(ratio[live].max(initial=0.0)), change, int(np.sum(start & ~intact))

    def on_output(self, frame) -> None:
        model = self.model
        motion = body_motion(frame, model, self.ids)
        sel = slice(None) if self.ids is None else self.ids
        f_ext = model.d_external_force.numpy()[sel].sum(axis=0)
        mass = float(model.particle_mass[sel].sum())
        wall = frame.wall_force.sum(axis=0)
        weight = float(np.linalg.norm(f_ext))
        accel = float(np.linalg.norm(f_ext - wall)) / mass
        g = weight / mass
        accel_g = accel / g if g > 0.0 else (0.0 if accel == 0.0 else np.inf)
        carried = float(np.linalg.norm(wall)) / weight if weight > 0.0 else np.inf
        quiet = motion.internal_speed <= self.internal_speed and accel_g <= self.contact_load
        quiet = quiet and carried >= self.support
        ratio_max, change, broken = self._bond_readings(frame, self._window.since is not None)
        ok = quiet and ratio_max <= self.bond_ratio and change <= self.bond_change and broken == 0
        if not ok:
            self._bonds = None
        self._window.add(frame.time, ok)
        self._now = frame.time
        self.last = {
            "time": frame.time,
            "internal_speed": motion.internal_speed,
            "support": carried,
            "acceleration_g": accel_g,
            "bond_ratio_max": ratio_max,
            "bond_change_max": change,
            "bonds_broken": broken,
        }

    def ready(self) -> bool:
        """True once the levels have held at every output over the last ``hold`` s."""
        return self._window.held(self._now, self.hold)


class RestCriterion:
    """Observer: ``at_rest()`` when the body ``ids`` has stayed below ``speed`` (m/s, mass centre) and
    ``spin`` (rad/s) at every output over ``hold`` s; ``rest_time`` (s) is when that window began,
    ``last`` the latest ``speed`` and ``spin``. With ``turn`` (rad) and ``move`` (m) it judges the
    pose instead: over ``hold`` the best-fit rotation of the spheres from their positions at the
    window's first output at most ``turn`` and the mass centre within ``move`` of where it was then
    (the undamped bonded pot keeps its spheres moving long after its pose has come to rest)."""

    def __init__(
        self,
        ids=None,
        speed: float = REST_SPEED,
        spin: float = REST_SPIN,
        hold: float = REST_HOLD,
        turn: float | None = None,
        move: float | None = None,
    ):
        if (turn is None) != (move is None) or (turn is not None and not (turn > 0.0 and move > 0.0)):
            raise ValueError(
                f"RestCriterion turn and move must both be > 0 or both None, got {turn!r}, {move!r}"
            )
        self.turn, self.move = turn, move
        self._pose = _PoseReference()
        if not (speed > 0.0 and spin > 0.0):
            raise ValueError(f"RestCriterion speed and spin must be > 0, got {speed!r}, {spin!r}")
        if not hold >= 0.0:
            raise ValueError(f"RestCriterion hold must be >= 0 s, got {hold!r}")
        self.ids = None if ids is None else np.asarray(ids)
        self.speed, self.spin, self.hold = speed, spin, hold
        self.model = None
        self.last: dict = {}
        self._window = _Window()
        self._now = -np.inf

    def on_start(self, sim) -> None:
        self.model = sim.model

    def on_output(self, frame) -> None:
        motion = body_motion(frame, self.model, self.ids)
        v = float(np.linalg.norm(motion.velocity))
        w = float(np.linalg.norm(motion.angular_velocity))
        ok = v <= self.speed and w <= self.spin
        self.last = {"time": frame.time, "speed": v, "spin": w}
        if self.turn is not None:
            sel = slice(None) if self.ids is None else self.ids
            x = np.array(frame.particle_position[sel], dtype=np.float64)
            mass = self.model.particle_mass[sel]
            centre = mass @ x / mass.sum()
            turn, move = self._pose.measure(x, centre, mass)
            ok = turn <= self.turn and move <= self.move
            if not ok:
                self._pose.restart(x, centre)
            self.last.update(turn=turn, move=move)
        self._window.add(frame.time, ok)
        self._now = frame.time

    @property
    def rest_time(self) -> float | None:
        """Start (s) of the current window below the levels, or None."""
        return self._window.since

    def at_rest(self) -> bool:
        """True once the levels have held at every output over the last ``hold`` s."""
        return self._window.held(self._now, self.hold)


class QuietCriterion:
    """Observer: ``ready()`` when a bonded body ``ids`` may continue as a rigid clump although it still
    vibrates: judged on its rigid-body motion and its contacts, not on its internal vibration (whose
    kinetic energy the switch then drops: ``RigidClump.switch_motion``). At every output over the last
    ``hold`` s:

    - its rigid-body speed, |v| + |w| r_max (mass-centre speed plus spin x its largest member distance
      from the mass centre, m/s), is at most ``speed`` (any contact of the clump is slow), or the walls
      touch it lightly, at most ``flight`` x its weight (free flight, which a clump follows exactly, or
      a graze along a wall; an impact ahead is left to :class:`LandingCriterion`);
    - the walls' force on it, averaged over the output interval (the cumulative wall impulses'
      increment / interval, so that the vibration's force swings average out), is at most ``load`` x
      |F_ext| (its weight): no impact is in progress (resting gives about 1, flight 0, an impact tens);
    - no bond broke and every intact bond's stress ratio is at most ``bond_ratio``;
    - with ``turn`` (rad) and ``move`` (m): its pose holds, the best-fit rotation of its spheres from
      their positions at the window's first output (Kabsch) at most ``turn`` and its mass centre within
      ``move`` of where it was then. A slow rigid motion under ``speed`` (a pot rotating at 1 rad/s in a
      wedge, turning 1 deg per 20 ms) is no rest: a clump wedged between walls keeps the pose it was
      given (static friction holds a rigid body), where the bonded pot's give lets it carry on; in
      flight too (a pot that became a clump in flight lands re-bonded without the vibration it fell
      with, and tips differently: measured). While no plane wall (the ground) carries it (at most
      ``flight`` x its weight: held by a mesh part), only until the simulation time ``pose_until`` s
      (None: always): a pose that still moves then is the undamped bonded pot rocking about a mean
      (held in barely open jaws it never stops: measured), whose every instant the clump may take.

    ``last`` holds the latest output's readings (``time``, ``speed``, ``load``, ``bond_ratio_max``,
    ``bonds_broken``, ``turn`` rad, ``move`` m)."""

    def __init__(
        self,
        ids=None,
        speed: float = 0.1,
        load: float = 1.5,
        bond_ratio: float = BOND_RATIO,
        hold: float = 0.02,
        flight: float = 0.1,
        turn: float | None = None,
        move: float | None = None,
        pose_until: float | None = None,
    ):
        for name, value in (("turn", turn), ("move", move)):
            if value is not None and not value > 0.0:
                raise ValueError(f"QuietCriterion {name} must be > 0 or None, got {value!r}")
        self.turn, self.move, self.pose_until = turn, move, pose_until
        self._pose = _PoseReference()
        self._pose_last: dict = {}
        self._now_output = -np.inf
        self._prev_impulse = None  # (w,3) every wall's cumulative impulse at the previous output
        self._held = True  # no plane wall carried the body over the latest interval
        if not flight >= 0.0:
            raise ValueError(f"QuietCriterion flight must be >= 0, got {flight!r}")
        self.flight = float(flight)
        for name, value in (("speed", speed), ("load", load), ("bond_ratio", bond_ratio)):
            if not value > 0.0:
                raise ValueError(f"QuietCriterion {name} must be > 0, got {value!r}")
        if not hold >= 0.0:
            raise ValueError(f"QuietCriterion hold must be >= 0 s, got {hold!r}")
        self.ids = None if ids is None else np.asarray(ids)
        self.speed, self.load, self.bond_ratio, self.hold = speed, load, bond_ratio, hold
        self.model = None
        self.last: dict = {}
        self._window = _Window()
        self._now = -np.inf
        self._prev = None  # (time, wall impulse sum, intact bonds) of the previous output

    def on_start(self, sim) -> None:
        self.model = sim.model

    def on_output(self, frame) -> None:
        model = self.model
        sel = slice(None) if self.ids is None else self.ids
        motion = body_motion(frame, model, self.ids)
        x = frame.particle_position[sel]
        centre = model.particle_mass[sel] @ x / model.particle_mass[sel].sum()
        reach = float(np.linalg.norm(x - centre, axis=1).max(initial=0.0))
        speed = (
            float(np.linalg.norm(motion.velocity)) + float(np.linalg.norm(motion.angular_velocity)) * reach
        )
        weight = float(np.linalg.norm(model.d_external_force.numpy()[sel].sum(axis=0)))
        impulse = frame.wall_impulse.sum(axis=0) if len(frame.wall_impulse) else np.zeros(3)
        intact = np.asarray(frame.bond_intact, dtype=bool)
        ok, load, broken = False, np.inf, 0
        if self._prev is not None and frame.time > self._prev[0]:
            t0, i0, intact0 = self._prev
            force = (impulse - i0) / (frame.time - t0)
            load = float(np.linalg.norm(force)) / weight if weight > 0.0 else 0.0
            broken = int(np.sum(intact0 & ~intact)) if len(intact0) == len(intact) else 0
            ratio = frame.bond_stress_ratio[intact] if len(intact) else np.zeros(0)
            ratio_max = float(ratio.max(initial=0.0))
            slow = speed <= self.speed or load <= self.flight
            ok = slow and load <= self.load and broken == 0 and ratio_max <= self.bond_ratio
            self._now_output = frame.time
            self._held = self._plane_load(frame, t0, weight) <= self.flight
            ok = self._pose_holds(x, centre) and ok
        else:
            ratio_max = (
                float(frame.bond_stress_ratio.max(initial=0.0)) if len(frame.bond_stress_ratio) else 0.0
            )
        self._prev = (frame.time, impulse.copy(), intact.copy())
        self._prev_impulse = np.array(frame.wall_impulse, dtype=np.float64).reshape(-1, 3)
        if not ok:  # a window starting at the next output measures the pose from here
            self._pose.restart(x, centre)
        self._window.add(frame.time, ok)
        self._now = frame.time
        self.last = {
            "time": frame.time,
            "speed": speed,
            "load": load,
            "bond_ratio_max": ratio_max,
            "bonds_broken": broken,
            **self._pose_last,
        }

    def _plane_load(self, frame, t0: float, weight: float) -> float:
        """The plane walls' mean force on the body over the interval from ``t0`` / its ``weight`` (N)."""
        planes = [k for k, w in enumerate(self.model.walls) if w.kind == "plane"]
        if not planes or self._prev_impulse is None:
            return 0.0
        now = np.asarray(frame.wall_impulse, dtype=np.float64)[planes].sum(axis=0)
        before = self._prev_impulse[planes].sum(axis=0)
        force = float(np.linalg.norm(now - before)) / (frame.time - t0)
        return force / weight if weight > 0.0 else 0.0

    def _pose_holds(self, x, centre) -> bool:
        """The pose level: within ``turn`` and ``move`` of the window's first pose (True if unset)."""
        if self.turn is None and self.move is None:
            return True
        if self.pose_until is not None and self._now_output > self.pose_until and self._held:
            return True
        mass = self.model.particle_mass if self.ids is None else self.model.particle_mass[self.ids]
        turn, move = self._pose.measure(x, centre, mass)
        self._pose_last = {"turn": turn, "move": move}
        return (self.turn is None or turn <= self.turn) and (self.move is None or move <= self.move)

    def ready(self) -> bool:
        """True once the levels have held at every output over the last ``hold`` s."""
        return self._window.held(self._now, self.hold)


class LandingCriterion:
    """Observer: ``ahead()`` when a rigid clump is about to land on a plane wall, or touches any wall
    while it moves fast, so that the contact can be simulated bonded (a clump lands like a stiff body:
    module doc). At an output, a member sphere i with normal approach speed u_i = -(v_i - v_wall) . n
    above ``speed`` (m/s) whose gap to the plane g_i = (x_i - p) . n - R_i is at most max(R_i, u_i
    ``lookahead``) (s of travel) is landing (``walls``: the planes' names; None: every plane). A mesh
    wall is not looked ahead to: a mean wall force over the interval above ``load`` x the body's weight
    while its rigid-body speed (as :class:`QuietCriterion`'s) exceeds ``speed`` is caught at the output
    that ends the interval (a graze below that load stays a clump). ``last``:
    ``time``, ``gap`` (m) and ``approach`` (m/s) of the most urgent member, ``wall``, or ``contact``."""

    def __init__(self, walls=None, speed: float = 0.1, lookahead: float = 3e-3, load: float = 1.5):
        self.load = float(load)
        if not (speed > 0.0 and lookahead > 0.0):
            raise ValueError(
                f"LandingCriterion speed and lookahead must be > 0, got {speed!r}, {lookahead!r}"
            )
        self.walls = None if walls is None else list(walls)
        self.speed, self.lookahead = speed, lookahead
        self.model = None
        self.last: dict = {}
        self._ahead = False
        self._planes: list = []
        self._impulse = None

    def on_start(self, sim) -> None:
        self.model = model = sim.model
        self._planes = []
        self._t0 = sim.time
        k = 0
        points = sim.plane_point.numpy()
        for wid, w in enumerate(model.walls):
            if w.kind != "plane":
                continue
            if self.walls is None or w.name in self.walls:
                self._planes.append(
                    (
                        wid,
                        w.name,
                        points[k].copy(),
                        np.asarray(w.normal, float),
                        np.asarray(w.velocity, float),
                    )
                )
            k += 1

    def on_output(self, frame) -> None:
        model = self.model
        r = model.particle_radius
        x, v = frame.particle_position, frame.particle_velocity
        self._ahead, self.last = False, {"time": frame.time}
        impulse = np.asarray(frame.wall_impulse, dtype=np.float64).copy()
        weight = float(np.linalg.norm(model.d_external_force.numpy().sum(axis=0)))
        force = 0.0
        if self._impulse is not None and frame.time > self._time:
            force = float(np.linalg.norm((impulse - self._impulse).sum(axis=0))) / (frame.time - self._time)
        if force > self.load * weight:
            motion = body_motion(frame, model)
            centre = model.particle_mass @ x / model.particle_mass.sum()
            reach = float(np.linalg.norm(x - centre, axis=1).max(initial=0.0))
            speed = (
                float(np.linalg.norm(motion.velocity))
                + float(np.linalg.norm(motion.angular_velocity)) * reach
            )
            if speed > self.speed:
                self._ahead = True
                self.last.update(contact=True, speed=speed)
        self._impulse, self._time = impulse, frame.time
        for _, name, point, normal, velocity in self._planes:
            p = point + velocity * (frame.time - self._t0)
            gap = (x - p) @ normal - r
            approach = -(v - velocity) @ normal
            landing = (approach > self.speed) & (gap <= np.maximum(r, approach * self.lookahead))
            if np.any(landing):
                i = int(np.argmin(np.where(landing, gap, np.inf)))
                self._ahead = True
                self.last.update(gap=float(gap[i]), approach=float(approach[i]), wall=name)

    def ahead(self) -> bool:
        """True when a member sphere was landing on a plane wall at the latest output."""
        return self._ahead
