"""Stability checks of a run: a ``SimulationUnstable`` naming the likely cause, not a silent blow-up.

Checked at every output and every ``check_interval`` steps: a non-finite position or velocity, an
overlap deeper than ``max_overlap_ratio`` x R*, kinetic energy above 100 x an upper estimate of the
energy the scene can supply (set by ``prepare``: the initial kinetic and elastic energy, the work of
the external forces across the domain, the wall speeds), or a sphere outside a box around the initial
scene and walls, widened by how far anything could travel in the run.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from kernels import integrate as ki
from workbench.engine.options import SimulationUnstable

__all__ = ["StabilityCheck"]


class StabilityCheck:
    """The checks of ``sim`` (a ``workbench.engine.Simulation``); ``prepare(duration)`` before a run."""

    def __init__(self, sim):
        self.sim = sim
        self.box = None  # (lower, upper) corners, m, of the domain a sphere must stay in
        self.energy_ref = float("nan")  # J, the most kinetic energy the run can supply

    def prepare(self, duration):
        """The domain box and the energy bound for a run of ``duration`` s from the current state."""
        sim = self.sim
        m = sim.model
        pts = [sim.position.numpy()]
        if m.plane_count:
            pts.append(sim.plane_point.numpy()[: m.plane_count])
        for mw in sim.meshes:
            pts.append(mw.vertices.numpy())
        pts = np.concatenate(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent = max(float(np.linalg.norm(hi - lo)), 10.0 * sim.neighbors.radius_max)
        v = sim.velocity.numpy()
        vmax = float(np.linalg.norm(v, axis=1).max())
        for mw in sim.meshes:
            vmax = max(vmax, float(np.linalg.norm(mw.vertex_velocity.numpy(), axis=1).max()))
        if m.plane_count:
            vmax = max(vmax, float(np.linalg.norm(m.d_plane_velocity.numpy(), axis=1).max()))
        dyn = ~m.particle_kinematic
        acc = 0.0
        if np.any(dyn):
            acc = float((np.linalg.norm(m.external_force[dyn], axis=1) / m.particle_mass[dyn]).max())
        margin = extent + vmax * duration + 0.5 * acc * duration**2
        self.box = (wp.vec3d(*(lo - margin)), wp.vec3d(*(hi + margin)))
        mass = m.particle_mass[dyn].sum()
        ke0 = self.kinetic_energy()[0]
        self.energy_ref = (
            ke0 + mass * (acc * (extent + margin) + 2.0 * vmax**2) + self.initial_elastic_energy() + 1e-30
        )

    def initial_elastic_energy(self) -> float:
        """Hertz energy 8/15 E* sqrt(R*) d^(5/2) (J) stored in the overlaps present now (spheres, planes)."""
        sim = self.sim
        m = sim.model
        x = sim.position.numpy()
        r = m.particle_radius
        e_tab = m.pair_tables["e_star"]
        energy = 0.0
        if sim.n > 1:
            # every touching pair is in the current Verlet list (half list, j > i, within r_i + r_j + skin)
            count = sim.neighbors.count.numpy()
            slots = sim.neighbors.index.numpy().reshape(sim.n, sim.neighbors.capacity)
            listed = np.arange(sim.neighbors.capacity)[None, :] < count[:, None]
            i, j = np.nonzero(listed)[0], slots[listed]
            if len(i):
                d = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
                ok = d > 0
                i, j, d = i[ok], j[ok], d[ok]
                r_star = r[i] * r[j] / (r[i] + r[j])
                e_star = e_tab[m.particle_material[i], m.particle_material[j]]
                energy += float(np.sum(8.0 / 15.0 * e_star * np.sqrt(r_star) * d**2.5))
        k = 0
        for w in m.walls:
            if w.kind != "plane":
                continue
            d = r - (x - sim.plane_point.numpy()[k]) @ w.normal
            d = np.where((d > 0) & (d < 2 * r), d, 0.0)
            e_star = e_tab[m.particle_material, w.material]
            energy += float(np.sum(8.0 / 15.0 * e_star * np.sqrt(r) * d**2.5))
            k += 1
        return energy

    def kinetic_energy(self):
        """Kinetic energy (J) of the dynamic spheres, and the diagnostics' flags (non-finite sphere + 1,
        sphere outside the box + 1; 0 when none)."""
        sim = self.sim
        m = sim.model
        ke = wp.zeros(1, dtype=wp.float64, device=sim.device)
        bad = wp.zeros(2, dtype=wp.int32, device=sim.device)
        box = self.box or (wp.vec3d(-1e300, -1e300, -1e300), wp.vec3d(1e300, 1e300, 1e300))
        wp.launch(
            ki.diagnostics,
            dim=sim.n,
            device=sim.device,
            inputs=[
                m.d_kinematic,
                m.d_inv_mass,
                m.d_inertia,
                sim.position,
                sim.velocity,
                sim.angular_velocity,
                box[0],
                box[1],
                ke,
                bad,
            ],
        )
        return float(ke.numpy()[0]), bad.numpy()

    def check(self):
        """Raise ``SimulationUnstable`` (step, time, cause) when the state is unstable."""
        sim = self.sim
        ke, bad = self.kinetic_energy()
        overlap = int(sim.overlap_flag.numpy()[0])
        m = sim.model
        dt_info = (
            f"dt = {sim.time_step:.3g} s is {sim.time_step / m.rayleigh_time_step:.2f} x the Rayleigh "
            f"step {m.rayleigh_time_step:.3g} s"
        )
        cause = None
        if bad[0]:
            cause = (
                f"NaN: sphere {bad[0] - 1} has a non-finite position or velocity; likely time step too "
                f"large: {dt_info}"
            )
        elif overlap:
            cause = (
                f"overlap too deep: a contact overlapped more than {sim._opts.max_overlap_ratio} x R*; "
                f"likely time step too large or impact too hard for the stiffness: {dt_info}"
            )
        elif not math.isfinite(ke) or ke > 100.0 * self.energy_ref:
            cause = (
                f"kinetic energy blow-up: {ke:.3g} J against at most {self.energy_ref:.3g} J available; "
                f"likely time step too large: {dt_info}"
            )
        elif bad[1]:
            k = bad[1] - 1
            cause = (
                f"particle left the domain: sphere {k} at {sim.position.numpy()[k].tolist()} m is outside "
                f"the box around the initial scene and walls; likely time step too large ({dt_info}) or "
                "a wall is missing"
            )
        if cause is not None:
            raise SimulationUnstable(
                f"simulation unstable at step {sim.step_count} (t = {sim.time:.6g} s): {cause}",
                sim.step_count,
                sim.time,
                cause.split(":")[0],
            )
