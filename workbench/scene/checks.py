"""Checks that make an accepted scene runnable, on the resolved scene (every particle placed, every wall
posed), each problem naming the spec field it comes from.

- Finite: body particles after their pose, mesh wall vertices after pose and scale (each input is finite
  on its own, but a pose can overflow), the Young's modulus E = 2 G (1 + nu) and the particle masses the
  engine derives from the materials; and no vector whose squared length overflows (positions, velocities,
  spins, forces, gravity: the engine's speeds, kinetic energies and time-step bounds square them), nor a
  kinetic energy that does.
- Domain: what the neighbour search can hold. `workbench.engine.neighbors.NeighborList` puts the centres
  on a `wp.HashGrid` with cells of width w = 2 R_max + skin (skin = 0.6 R_min, the engine default) and
  converts each coordinate to an int32 cell index (saturating at +-2^31, so beyond that distinct cells
  merge); its rebuild criterion cuts the particles' bounding box into blocks of 1.5 w per axis and takes
  the block counts as int64 and their product (it must not overflow: at most 2^20 blocks per axis keeps
  the product below 2^60). Hence: every centre coordinate |x| <= 2^30 w (half the hash grid's range,
  leaving room to move) and the extent of the centres along each axis <= 2^20 w.
- Initial overlaps: two spheres whose overlap d = r_i + r_j - |x_i - x_j| exceeds R* = r_i r_j /
  (r_i + r_j) (half the radius for equal spheres), coincident centres included, are refused. That is the
  engine's own stability limit (`EngineOptions.max_overlap_ratio` = 1 x R*: a run stops when an overlap
  gets deeper): a scene that starts beyond it cannot run, and a coincident pair has no contact normal.
  Bonded bodies' packings touch (d = 0) or leave gaps, far inside this limit. Against a plane wall R* is
  the sphere's radius: a centre behind the plane (by less than a radius; the engine ignores spheres wholly
  behind it) is refused, naming the sphere and the wall.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: hash-grid cell coordinate bound (cells of width 2 R_max + skin) and bounding-box extent bound, in cells
COORDINATE_CELLS = 2.0**30
EXTENT_CELLS = 2.0**20
#: the engine's default Verlet skin, x the smallest radius (workbench.engine.model)
SKIN_FACTOR = 0.6
#: refused initial overlap, x R* (the engine's default max_overlap_ratio)
OVERLAP_RATIO = 1.0
#: at most this many problems of one kind are listed
MAX_LISTED = 10

_AXES = "xyz"
#: scenes of at most this many particles test every pair for overlaps (no k-d tree)
_ALL_PAIRS_UP_TO = 512


class _Particles:
    """Every particle of the scene: positions (n, 3) m, radii (n,) m and how to name particle k."""

    def __init__(self, scene: Any):
        spheres = scene.spec.spheres
        self.spheres = spheres
        self.bodies = scene.bodies
        self.body_paths = {b.name: f"bodies[{i}]" for i, b in enumerate(scene.spec.bodies)}
        self.starts = np.cumsum([len(spheres)] + [len(b.radii) for b in scene.bodies])
        parts = [np.asarray(spheres.position, float).reshape(-1, 3)] + [b.positions for b in scene.bodies]
        self.position = np.concatenate(parts) if parts else np.zeros((0, 3))
        radii = [np.asarray(spheres.radius, float).reshape(-1)] + [b.radii for b in scene.bodies]
        self.radius = np.concatenate(radii) if radii else np.zeros(0)

    def name(self, k: int) -> str:
        """The field that places particle k: `spheres[3].position` (or `spheres.position[3]`), or
        `bodies[0].pose.translation (particle 12)`."""
        n = len(self.spheres)
        if k < n:
            return self.spheres.path("position", k)
        b = int(np.searchsorted(self.starts, k, side="right")) - 1
        body = self.bodies[b]
        path = self.body_paths.get(body.name, f"bodies.{body.name}")
        return f"{path}.pose.translation (particle {k - self.starts[b]})"


def _length(value: float) -> str:
    return f"{value:.3g} m"


def finite_problems(scene: Any) -> list[str]:
    """Non-finite values the resolution derived from finite inputs."""
    out: list[str] = []
    for i, body in enumerate(scene.bodies):
        if not np.all(np.isfinite(body.positions)):
            out.append(
                f"bodies[{i}].pose: places particles at non-finite positions (the translation or the "
                "shape's size is too large)"
            )
    for i, wall in enumerate(scene.walls):
        if wall.kind == "mesh" and not np.all(np.isfinite(wall.vertices)):
            out.append(f"walls[{i}].pose: gives non-finite vertex positions (scale or translation too large)")
    for name, m in scene.materials.items():
        young = 2.0 * m.shear_modulus * (1.0 + m.poisson_ratio)
        if not math.isfinite(young):
            out.append(
                f"materials.{name}.shear_modulus: too large: E = 2 G (1 + nu) overflows, "
                f"got G = {m.shear_modulus:g} Pa"
            )
    spheres = scene.spec.spheres
    for k in range(len(spheres.material_names)):
        name = spheres.material_names[k]
        mat = scene.materials.get(name)
        if mat is None:
            continue
        r = np.asarray(spheres.radius)[np.asarray(spheres.material_index) == k]
        with np.errstate(over="ignore", under="ignore"):
            mass = mat.density * 4.0 / 3.0 * np.pi * r**3
        bad = np.flatnonzero(~(np.isfinite(mass) & (mass > 0.0)))
        if len(bad):
            j = int(np.flatnonzero(np.asarray(spheres.material_index) == k)[bad[0]])
            out.append(
                f"{spheres.path('radius', j)} and materials.{name}.density: the mass 4/3 pi r^3 rho of "
                f"radius {float(r[bad[0]]):g} m and density {mat.density:g} kg/m^3 is not a finite number "
                "> 0 kg"
            )
    for i, body in enumerate(scene.bodies):
        with np.errstate(over="ignore", under="ignore"):
            mass = body.particle_density * 4.0 / 3.0 * np.pi * body.radii**3
        if not np.all(np.isfinite(mass) & (mass > 0.0)):
            out.append(
                f"bodies[{i}] and materials.{body.material}.density: the particle mass 4/3 pi r^3 rho is "
                f"not a finite number > 0 kg (particle density {body.particle_density:g} kg/m^3)"
            )
    return out


def _square_overflows(v: np.ndarray) -> np.ndarray:
    """(k,) bool: rows of v (k, 3) whose squared length (what the engine's speeds, energies and time-step
    bounds are made of) is not finite."""
    with np.errstate(over="ignore", invalid="ignore"):
        return ~np.isfinite(np.sum(np.asarray(v, float).reshape(-1, 3) ** 2, axis=1))


def magnitude_problems(scene: Any) -> list[str]:
    """Vectors too long for the engine to square (speeds, kinetic energies, time-step bounds): finite
    inputs of magnitude above ~1e154."""
    out: list[str] = []
    spheres = scene.spec.spheres
    for column in ("position", "velocity", "angular_velocity", "force"):
        bad = np.flatnonzero(_square_overflows(getattr(spheres, column)))
        for i in bad[:MAX_LISTED].tolist():
            out.append(f"{spheres.path(column, i)}: too large: its squared length overflows")
    if len(spheres):
        r = np.asarray(spheres.radius, float)
        rho = np.array([scene.materials[spheres.material(i)].density for i in range(len(spheres))])
        with np.errstate(over="ignore", invalid="ignore"):
            mass = rho * 4.0 / 3.0 * np.pi * r**3
            energy = mass * np.sum(np.asarray(spheres.velocity) ** 2, axis=1) + 0.4 * mass * r**2 * np.sum(
                np.asarray(spheres.angular_velocity) ** 2, axis=1
            )
        for i in np.flatnonzero(~np.isfinite(energy))[:MAX_LISTED].tolist():
            out.append(f"{spheres.path('velocity', i)}: too large: the sphere's kinetic energy overflows")
    sim = scene.spec.simulation
    if _square_overflows(sim.gravity).any():
        out.append("simulation.gravity: too large: its squared length overflows")
    for i, body in enumerate(scene.spec.bodies):
        for name in ("velocity", "angular_velocity"):
            if _square_overflows(getattr(body, name)).any():
                out.append(f"bodies[{i}].{name}: too large: its squared length overflows")
    for i, body in enumerate(scene.bodies):
        if not out:
            v, w = body.particle_velocities()
            if _square_overflows(v).any() or _square_overflows(w).any():
                out.append(f"bodies[{i}].angular_velocity: too large: the particles' speeds overflow")
    for i, wall in enumerate(scene.spec.walls):
        if wall.kind == "plane":
            for name in ("point", "velocity"):
                if _square_overflows(getattr(wall, name)).any():
                    out.append(f"walls[{i}].{name}: too large: its squared length overflows")
            continue
        motions = wall.motion if isinstance(wall.motion, list | tuple) else [wall.motion]
        single = not isinstance(wall.motion, list | tuple)
        for k, motion in enumerate(motions):
            velocity = getattr(motion, "velocity", None)
            if velocity is not None and _square_overflows(velocity).any():
                where = f"walls[{i}].motion" if single else f"walls[{i}].motion[{k}]"
                out.append(f"{where}.velocity: too large: its squared length overflows")
        resolved = scene.walls[i] if i < len(scene.walls) else None
        if not out and resolved is not None and resolved.motion is not None:
            with np.errstate(over="ignore", invalid="ignore"):
                _, speeds = resolved.motion(0.0)
            if _square_overflows(speeds).any():
                out.append(f"walls[{i}].motion: too large: the wall's vertex speeds overflow when squared")
    return out


def domain_problems(particles: _Particles) -> list[str]:
    """Centres the neighbour grid cannot hold (module docstring)."""
    x, r = particles.position, particles.radius
    if not len(r):
        return []
    width = 2.0 * float(r.max()) + SKIN_FACTOR * float(r.min())
    cells = f"cells of 2 R_max + skin = {_length(width)}"
    out: list[str] = []
    limit = COORDINATE_CELLS * width
    far = np.flatnonzero(np.any(np.abs(x) > limit, axis=1))
    for k in far[:MAX_LISTED].tolist():
        axis = int(np.argmax(np.abs(x[k])))
        out.append(
            f"{particles.name(k)}: {_AXES[axis]} = {x[k, axis]:g} m is outside the domain the neighbour grid "
            f"can hold: every coordinate must be within +-{_length(limit)} (2^30 {cells})"
        )
    if len(far) > MAX_LISTED:
        out.append(f"spheres: {len(far) - MAX_LISTED} more particles outside the domain")
    if out:
        return out
    extent_limit = EXTENT_CELLS * width
    for axis in range(3):
        lo, hi = int(np.argmin(x[:, axis])), int(np.argmax(x[:, axis]))
        extent = float(x[hi, axis] - x[lo, axis])
        if extent > extent_limit:
            a = _AXES[axis]
            out.append(
                f"{particles.name(lo)} ({a} = {x[lo, axis]:g} m) and {particles.name(hi)} "
                f"({a} = {x[hi, axis]:g} m): the particles span {_length(extent)} along {a}; the "
                f"neighbour grid holds at most {_length(extent_limit)} (2^20 {cells}); move them nearer"
            )
    return out


def overlap_problems(particles: _Particles) -> list[str]:
    """Initial pairs overlapping by more than OVERLAP_RATIO x R* (module docstring)."""
    x, r = particles.position, particles.radius
    if len(r) < 2:
        return []
    reach = 2.0 * float(r.max())
    if len(r) <= _ALL_PAIRS_UP_TO:  # every pair: a small scene need not import scipy (0.3 s of start-up)
        i, j = np.triu_indices(len(r), k=1)
        near = np.linalg.norm(x[i] - x[j], axis=1) <= reach
        pairs = np.stack([i[near], j[near]], axis=1)
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(x).query_pairs(reach, output_type="ndarray")
    if not len(pairs):
        return []
    i, j = pairs[:, 0], pairs[:, 1]
    distance = np.linalg.norm(x[i] - x[j], axis=1)
    overlap = r[i] + r[j] - distance
    r_star = r[i] * r[j] / (r[i] + r[j])
    bad = np.flatnonzero(overlap > OVERLAP_RATIO * r_star)
    bad = bad[np.lexsort((j[bad], i[bad]))]
    out: list[str] = []
    for k in bad[:MAX_LISTED].tolist():
        a, b = int(i[k]), int(j[k])
        what = (
            "have the same centre"
            if distance[k] <= 1e-9 * r_star[k]
            else f"overlap by {overlap[k]:.3g} m (centres {distance[k]:.3g} m apart)"
        )
        out.append(
            f"{particles.name(a)} and {particles.name(b)}: the spheres {what}; the initial overlap "
            f"r_i + r_j - distance must be <= R* = r_i r_j / (r_i + r_j) = {r_star[k]:.3g} m"
        )
    if len(bad) > MAX_LISTED:
        out.append(f"spheres: {len(bad) - MAX_LISTED} more pairs overlap too deeply")
    return out


def plane_problems(particles: _Particles, scene: Any) -> list[str]:
    """Spheres that start overlapping a plane wall by more than their radius (R* of a sphere-wall contact):
    centre behind the plane, but less than a radius behind (the engine ignores spheres wholly behind)."""
    x, r = particles.position, particles.radius
    out: list[str] = []
    for w, wall in enumerate(scene.walls):
        if wall.kind != "plane" or not len(r):
            continue
        dist = (x - wall.point) @ wall.normal
        bad = np.flatnonzero((dist < 0.0) & (dist > -r))
        for k in bad[:MAX_LISTED].tolist():
            out.append(
                f"{particles.name(k)}: the sphere's centre is {-dist[k]:.3g} m behind walls[{w}] "
                f"({wall.name!r}); its initial overlap with a wall must be <= its radius ({r[k]:.3g} m)"
            )
        if len(bad) > MAX_LISTED:
            out.append(f"walls[{w}]: {len(bad) - MAX_LISTED} more spheres start behind it")
    return out


def runnable_problems(scene: Any) -> list[str]:
    """Every problem that would keep the resolved scene from running (finite values, the neighbour grid's
    domain, vector magnitudes, initial overlaps), the first kind found."""
    out = finite_problems(scene)
    if out:
        return out
    particles = _Particles(scene)
    out = domain_problems(particles) or magnitude_problems(scene)
    if out:
        return out
    return overlap_problems(particles) + plane_problems(particles, scene)
