"""Small scenes for the engine tests (SI units)."""

import numpy as np

from workbench.engine import EngineOptions, SceneBuilder, Simulation

SOFT = dict(density=1000.0, poisson_ratio=0.3, shear_modulus=1.0e7)  # stiff enough for small overlaps


def sphere_on_wall(
    device,
    velocity,
    wall="plane",
    restitution=1.0,
    friction=0.0,
    rolling_friction=0.0,
    radius=1e-3,
    height=None,
    angular_velocity=(0.0, 0.0, 0.0),
    gravity=(0.0, 0.0, 0.0),
    material=SOFT,
    wall_velocity=(0.0, 0.0, 0.0),
    mesh=None,
    motion=None,
    **options,
):
    """One sphere above the wall z = 0 (plane, or a mesh (vertices, faces) in that plane)."""
    b = SceneBuilder(gravity=gravity)
    m = b.add_material("m", **material)
    b.set_interaction(
        m, m, restitution=restitution, static_friction=friction, rolling_friction=rolling_friction
    )
    z = radius * 1.0001 if height is None else height
    b.add_spheres([[0.0, 0.0, z]], radius, m, velocity=[velocity], angular_velocity=[angular_velocity])
    if wall == "plane":
        b.add_plane_wall("w", m, point=(0, 0, 0), normal=(0, 0, 1), velocity=wall_velocity)
    else:
        vertices, faces = mesh
        b.add_mesh_wall("w", m, vertices, faces, motion=motion)
    return Simulation(b.finalize(device, EngineOptions(**options)))


def fan_mesh(n=6, size=0.01, center=(0.0, 0.0)):
    """A flat fan of n triangles around a vertex at ``center`` in the plane z = 0, normals +z."""
    ang = np.arange(n) * 2 * np.pi / n
    rim = np.stack([center[0] + size * np.cos(ang), center[1] + size * np.sin(ang), 0 * ang], axis=1)
    vertices = np.vstack([[center[0], center[1], 0.0], rim])
    faces = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)])
    return vertices, faces


def until_separated(sim, max_time, chunk=50):
    """Step until the sphere has left the wall (no force for a chunk after contact); return steps."""
    touched = False
    while sim.time < max_time:
        peak = 0.0
        for _ in range(chunk):
            sim.step()
            peak = max(peak, float(np.abs(sim.wall_force.numpy()[0]).max()))
        if peak > 0.0:
            touched = True
        elif touched:
            return
    raise AssertionError("the sphere did not leave the wall in time")


class Trace:
    """The states a check reads, taken at `output()` (after `step`, or at each of `run`'s outputs): kept
    as the engine gave them (source "engine"), or written with the default (compact) `ResultWriter` and
    read back with `read_results` (source "file"), so the same closed-form checks run on what a default
    result file holds. `read()` returns the series stacked over the outputs: time (k,), position,
    velocity, angular_velocity (k, n, 3), wall_force, wall_impulse (k, w, 3), wall_peak_force (k, w),
    bond_intact (k, m); `exact` is False where the particle series were rounded."""

    def __init__(self, sim, source, folder):
        self.sim, self.source = sim, source
        self.exact = source == "engine"  # checks to the scheme's rounding run on the engine's own state
        self.frames = []
        self.writer = None
        if source == "file":
            from workbench.results import ResultWriter

            self.writer = ResultWriter(folder / f"trace{id(self)}.h5", sim.model, "{}", "[]", compact=True)
            self.writer.on_start(sim)

    def on_output(self, frame):
        if self.writer is not None:
            self.writer.on_output(frame)
        else:
            self.frames.append(frame)

    def output(self):
        self.on_output(self.sim.frame())

    def step(self, count=1):
        self.sim.step(count)
        self.output()

    def run(self, duration, output_interval):
        self.sim.run(duration, output_interval, observers=[self], keep_frames=False)

    def read(self):
        from types import SimpleNamespace

        if self.writer is None:
            fr = self.frames
            return SimpleNamespace(
                exact=True,
                time=np.array([f.time for f in fr]),
                position=np.stack([f.particle_position for f in fr]),
                velocity=np.stack([f.particle_velocity for f in fr]),
                angular_velocity=np.stack([f.particle_angular_velocity for f in fr]),
                wall_force=np.stack([f.wall_force for f in fr]),
                wall_impulse=np.stack([f.wall_impulse for f in fr]),
                wall_peak_force=np.stack([f.wall_peak_force for f in fr]),
                bond_intact=np.stack([f.bond_intact for f in fr]),
            )
        from workbench.results import read_results

        r = read_results(self.writer.close())
        walls = list(r.walls.values())

        def wall(key):
            return np.stack([getattr(w, key) for w in walls], axis=1) if walls else np.zeros((len(r.time), 0))

        return SimpleNamespace(
            exact=False,
            time=r.time,
            position=r.particle_position.astype(np.float64),
            velocity=r.particle_velocity.astype(np.float64),
            angular_velocity=r.particle_angular_velocity.astype(np.float64),
            wall_force=wall("force"),
            wall_impulse=wall("impulse"),
            wall_peak_force=wall("peak_force"),
            bond_intact=r.bond_intact,
            precision=r.particle_precision,
        )
