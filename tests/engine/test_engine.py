"""Engine-level behaviour: determinism, time step, instability detection, outputs, bad input."""

import pickle

import numpy as np
import pytest
from engine_scenes import SOFT, fan_mesh

from workbench.engine import EngineOptions, SceneBuilder, Simulation, SimulationUnstable
from workbench.engine.timestep import rayleigh_time_step

R = 1e-3


def _block(device, n=4, options=None, speed=1.0, mesh=False):
    """An n x n x n simple-cubic block of touching spheres bonded to their neighbours, falling onto a
    plate (or a mesh fan) at ``speed``."""
    b = SceneBuilder(gravity=(0.0, 0.0, -9.81))
    pot = b.add_material("pot", **SOFT)
    steel = b.add_material("steel", density=7850.0, poisson_ratio=0.28, shear_modulus=8.2e10)
    b.set_interaction(pot, pot, restitution=0.3, static_friction=0.9, rolling_friction=0.4)
    b.set_interaction(pot, steel, restitution=0.2, static_friction=0.8, rolling_friction=0.3)
    g = np.arange(n) * 2 * R
    x, y, z = np.meshgrid(g, g, g + 1.05 * R, indexing="ij")
    pos = np.stack([x.ravel(), y.ravel(), z.ravel()], 1) + [1e-4, 2e-4, 0.0]
    idx = np.arange(n**3).reshape(n, n, n)
    pairs = np.concatenate(
        [
            np.stack([idx[:-1].ravel(), idx[1:].ravel()], 1),
            np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
            np.stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()], 1),
        ]
    )
    b.add_spheres(pos, R, pot, velocity=np.tile([0.1, 0.0, -speed], (len(pos), 1)))
    b.add_bonds(pairs, 1e8, 1e8, 2e5, 2e5, 0.8 * R)
    if mesh:
        b.add_mesh_wall("plate", steel, *fan_mesh(6, 0.05))
    else:
        b.add_plane_wall("plate", steel)
    return Simulation(b.finalize(device, options or EngineOptions()))


def test_bit_identical_runs(device):
    if device != "cpu":
        pytest.skip("bit-identical results are promised on the CPU (CUDA atomics sum in any order)")
    runs = []
    for _ in range(2):
        sim = _block(device, mesh=True)
        frames = sim.run(2e-3, 1e-3)
        runs.append(frames)
    for fa, fb in zip(*runs, strict=True):
        for name in (
            "particle_position",
            "particle_velocity",
            "particle_angular_velocity",
            "wall_impulse",
            "wall_particle_impulse",
            "bond_stress_ratio",
        ):
            assert np.array_equal(getattr(fa, name), getattr(fb, name)), name
        assert np.array_equal(fa.triangle_impulse["plate"], fb.triangle_impulse["plate"])
    assert np.linalg.norm(runs[0][-1].wall_impulse[0]) > 0  # the block did hit the plate


def test_automatic_time_step_is_a_rayleigh_fraction(device):
    sim = _block(device, n=2, options=EngineOptions(rayleigh_fraction=0.2))
    m = sim.model
    ray = rayleigh_time_step(R, SOFT["density"], SOFT["shear_modulus"], SOFT["poisson_ratio"])
    assert m.rayleigh_time_step == pytest.approx(ray, rel=1e-12)
    assert sim.time_step == pytest.approx(
        min(0.2 * ray, m.time_step_bounds["hertz"], m.time_step_bounds["bond"])
    )
    assert _block(device, n=2, options=EngineOptions(time_step=1e-7)).time_step == 1e-7


def test_run_outputs_and_observers(device):
    sim = _block(device, n=2, options=EngineOptions(time_step=2.5e-6))  # 100 steps per output
    calls = []

    class Obs:
        def on_start(self, s):
            calls.append("start")

        def on_output(self, frame):
            calls.append(frame.time)

        def on_finish(self, s):
            calls.append("finish")

    progress = []
    frames = sim.run(1e-3, 2.5e-4, observers=[Obs()], progress=lambda *a: progress.append(a))
    times = [f.time for f in frames]
    assert calls[0] == "start" and calls[-1] == "finish" and calls[1:-1] == times
    assert times[0] == 0.0 and times[-1] == pytest.approx(1e-3, abs=sim.time_step)
    assert len(frames) == 5 and progress and progress[-1][0] == pytest.approx(1e-3, abs=sim.time_step)
    f = frames[-1]
    assert f.particle_position.shape == (8, 3) and f.wall_particle_impulse.shape == (1, 8, 3)
    assert f.bond_intact.shape == (12,) and f.bond_intact.dtype == bool
    # cumulative impulse = sum over the intervals of the per-particle impulses
    total = sum(fr.wall_particle_impulse[0].sum(axis=0) for fr in frames)
    np.testing.assert_allclose(total, f.wall_impulse[0], rtol=1e-12, atol=1e-20)


def test_run_without_keeping_frames_still_feeds_observers(device):
    kept = _block(device, n=2).run(1e-3, 2.5e-4)
    seen = []

    class Obs:  # on_start / on_finish are optional
        def on_output(self, frame):
            seen.append(frame)

    assert _block(device, n=2).run(1e-3, 2.5e-4, observers=[Obs()], keep_frames=False) == []
    assert [f.time for f in seen] == [f.time for f in kept]
    np.testing.assert_array_equal(seen[-1].particle_position, kept[-1].particle_position)


def test_simulation_unstable_survives_pickling():
    # Worker processes send it back to the parent; its step, time and cause must come along.
    err = pickle.loads(pickle.dumps(SimulationUnstable("unstable at step 7", 7, 1e-4, "NaN")))
    assert (str(err), err.step, err.time, err.cause) == ("unstable at step 7", 7, 1e-4, "NaN")


def test_too_large_time_step_raises_simulation_unstable(device):
    opts = EngineOptions(time_step=3.0 * rayleigh_time_step(R, SOFT["density"], SOFT["shear_modulus"], 0.3))
    sim = _block(device, n=3, options=opts, speed=2.0)
    with pytest.raises(SimulationUnstable) as err:
        sim.run(5e-3, 5e-3)
    msg = str(err.value)
    assert "time step too large" in msg and "step" in msg and "t = " in msg
    assert err.value.step > 0 and err.value.time > 0


def test_particle_leaving_the_domain_is_reported(device):
    # two spheres created half overlapped fly apart (their elastic energy is allowed for, so no energy
    # alarm) and leave the box around the initial scene
    b = SceneBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material("m", **SOFT)
    b.set_interaction(m, m, restitution=1.0, static_friction=0.5)
    b.add_spheres([[0, 0, 0], [1.5 * R, 0, 0]], R, m)
    sim = Simulation(b.finalize(device, EngineOptions(max_overlap_ratio=2.0, check_interval=50)))
    with pytest.raises(SimulationUnstable, match="left the domain"):
        sim.run(0.1, 0.1)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda b: b.add_material("x", density=-1.0, poisson_ratio=0.3, shear_modulus=1e6), "density"),
        (lambda b: b.add_material("x", density=1.0, poisson_ratio=0.6, shear_modulus=1e6), "poisson_ratio"),
        (lambda b: b.set_interaction(0, 0, restitution=0.0, static_friction=0.5), r"restitution.*\(0, 1\]"),
        (lambda b: b.set_interaction(0, 0, restitution=1.5, static_friction=0.5), "restitution"),
        (lambda b: b.set_interaction(0, 7, restitution=0.5, static_friction=0.5), "unknown material"),
        (lambda b: b.add_spheres([[0, 0, 0]], -1e-3, 0), "radius"),
        (lambda b: b.add_spheres([[0, 0, np.nan]], 1e-3, 0), "position"),
        (lambda b: b.add_bonds([[0, 5]], 1, 1, 1, 1, 1e-3), r"sphere ids in \[0, 2\)"),
        (lambda b: b.add_bonds([[0, 1]], 1, -1, 1, 1, 1e-3), "shear_stiffness"),
        (lambda b: b.add_plane_wall("p", "steel"), "unknown material"),
        (lambda b: b.add_plane_wall("p", 0, normal=(0, 0, 0)), "normal"),
        (lambda b: b.add_mesh_wall("m", 0, np.zeros((3, 3)), [[0, 1, 3]]), "faces"),
    ],
)
def test_bad_input_names_the_field(call, match):
    b = SceneBuilder()
    m = b.add_material("m", **SOFT)
    b.add_spheres([[0, 0, 0], [0.003, 0, 0]], R, m)
    with pytest.raises(ValueError, match=match):
        call(b)


def test_missing_interaction_and_bad_options_are_reported():
    b = SceneBuilder()
    m = b.add_material("m", **SOFT)
    steel = b.add_material("steel", **SOFT)
    b.add_spheres([[0, 0, 0]], R, m)
    b.add_plane_wall("p", steel)
    b.set_interaction(m, m, restitution=0.5, static_friction=0.5)
    with pytest.raises(ValueError, match="'m' and 'steel'"):
        b.finalize("cpu")
    b.set_interaction(m, steel, restitution=0.5, static_friction=0.5)
    with pytest.raises(ValueError, match="damping"):
        b.finalize("cpu", EngineOptions(damping="viscous"))
    with pytest.raises(ValueError, match="rolling"):
        b.finalize("cpu", EngineOptions(rolling="type_c"))
