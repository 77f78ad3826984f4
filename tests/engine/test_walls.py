"""Walls: triangle meshes must act like the plane they tile; moving walls; per-wall outputs."""

import numpy as np
import pytest
from engine_scenes import fan_mesh, sphere_on_wall, until_separated

R = 1e-3
V_IN = (0.3, 0.1, -1.0)


def _bounce(device, **kw):
    sim = sphere_on_wall(device, V_IN, restitution=0.5, friction=0.3, height=R * 1.001, **kw)
    frames = sim.run(4e-4, 1e-4)
    return sim, frames


@pytest.mark.parametrize("hit", ["vertex", "edge", "face"])
def test_mesh_hit_equals_plane(device, hit):
    """A fan of six triangles around a vertex: hitting the vertex, a shared edge or a face interior gives
    the plane's force history and rebound (one contact, not one per triangle)."""
    plane, plane_frames = _bounce(device)
    center = {"vertex": (0.0, 0.0), "edge": (-0.004, 0.0), "face": (-0.004, -0.002)}[hit]
    mesh, mesh_frames = _bounce(device, wall="mesh", mesh=fan_mesh(6, 0.01, center))
    for fp, fm in zip(plane_frames, mesh_frames, strict=True):
        # same arithmetic up to the closest-point rounding (~1e-16 m on 1e-3 m)
        np.testing.assert_allclose(fm.particle_velocity, fp.particle_velocity, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            fm.particle_angular_velocity, fp.particle_angular_velocity, rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(fm.wall_impulse, fp.wall_impulse, rtol=1e-9, atol=1e-18)
        np.testing.assert_allclose(fm.wall_peak_force, fp.wall_peak_force, rtol=1e-9, atol=1e-15)
    assert mesh_frames[-1].particle_velocity[0, 2] > 0.4  # it did bounce


def test_triangle_and_particle_impulses_sum_to_wall_impulse(device):
    sim, frames = _bounce(device, wall="mesh", mesh=fan_mesh(6, 0.01, (-0.0005, 0.0002)))
    total = np.zeros(3)
    for prev, fr in zip(frames[:-1], frames[1:], strict=True):
        increment = fr.wall_impulse[0] - prev.wall_impulse[0]
        np.testing.assert_allclose(fr.triangle_impulse["w"].sum(axis=0), increment, rtol=1e-12, atol=1e-20)
        np.testing.assert_allclose(fr.wall_particle_impulse[0].sum(axis=0), increment, rtol=1e-12, atol=1e-20)
        total += increment
    # the impulse on the wall is minus the sphere's momentum change
    mass = sim.model.particle_mass[0]
    np.testing.assert_allclose(total, -mass * (frames[-1].particle_velocity[0] - np.array(V_IN)), rtol=1e-9)
    assert np.isnan(frames[-1].wall_peak_normal_force[0])


def test_plane_peak_normal_force_and_torque(device):
    sim, frames = _bounce(device)
    peak = max(f.wall_peak_normal_force[0] for f in frames)
    assert peak == pytest.approx(max(f.wall_peak_force[0] for f in frames), rel=0.05)  # mostly normal
    assert peak > 0
    sim2 = sphere_on_wall(device, V_IN, restitution=0.5, friction=0.3, height=R * 1.001)
    for _ in range(200):
        x = sim2.position.numpy()[0].copy()  # the force of a step acts at the position it starts from
        sim2.step()
        f = sim2.frame()
        if np.linalg.norm(f.wall_force[0]) > 0:
            # moment about the origin of a force at the contact point c = (x, y, 0) below the centre
            c = np.array([x[0], x[1], 0.0])
            np.testing.assert_allclose(f.wall_torque[0], np.cross(c, f.wall_force[0]), rtol=1e-9, atol=1e-20)


@pytest.mark.parametrize("wall", ["plane", "mesh"])
def test_moving_wall_shifts_elastic_rebound_by_twice_its_speed(device, wall, trace):
    v, u = 1.0, 0.2  # sphere falls at v onto a wall rising at u
    kw = {}
    if wall == "plane":
        kw["wall_velocity"] = (0.0, 0.0, u)
    else:
        vertices, faces = fan_mesh(6, 0.01)

        def motion(t):
            return vertices + [0.0, 0.0, u * t], np.tile([0.0, 0.0, u], (len(vertices), 1))

        kw.update(wall="mesh", mesh=(vertices, faces), motion=motion)
    sim = sphere_on_wall(device, (0.0, 0.0, -v), restitution=1.0, height=R * 1.001, time_step=2e-7, **kw)
    tr = trace(sim)
    until_separated(sim, 2e-3)
    tr.output()
    # elastic in the wall frame: v + u in, v + u out, so v + 2u in the lab; energy error O(dt^2)
    assert tr.read().velocity[-1, 0, 2] == pytest.approx(v + 2 * u, rel=1e-3)
