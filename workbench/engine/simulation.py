"""``Simulation``: the step loop over a ``Model`` (mutable state, neighbour list, walls, outputs)."""

from __future__ import annotations

import math
import time as _time

import numpy as np
import warp as wp

from kernels import bonds as kb
from kernels import integrate as ki
from kernels import neighbors as kn
from kernels import particles as kp
from kernels import walls as kw
from workbench.engine.frame import Frame
from workbench.engine.model import Model
from workbench.engine.options import SimulationUnstable

_ZERO3 = np.zeros(3)
MAX_BLOCKS = 32768
SPANS_RESET = np.array([0.0] + [-np.inf] * 3 + [np.inf] * 3)


class _MeshWall:
    """Device data of one triangle-mesh wall."""

    def __init__(self, wid, wall, n, device):
        self.wid = wid
        self.name = wall.name
        self.material = wall.material
        self.motion = wall.motion
        self.faces_np = wall.faces
        verts = np.asarray(wall.vertices, dtype=float)
        vel = np.zeros_like(verts)
        if self.motion is not None:
            verts, vel = self._call_motion(0.0, verts.shape)
        self.vertices = wp.array(verts, dtype=wp.vec3d, device=device)
        self.vertex_velocity = wp.array(vel, dtype=wp.vec3d, device=device)
        self.points = wp.array(verts.astype(np.float32), dtype=wp.vec3, device=device)
        self.faces = wp.array(wall.faces.reshape(-1), dtype=wp.int32, device=device)
        self.mesh = wp.Mesh(points=self.points, indices=self.faces)
        self.shape = verts.shape
        slots = kw.HISTORY_SLOTS
        self.count = [wp.zeros(n, dtype=wp.int32, device=device) for _ in range(2)]
        self.normal = [wp.zeros(n * slots, dtype=wp.vec3d, device=device) for _ in range(2)]
        self.history = [wp.zeros(n * slots, dtype=wp.vec3d, device=device) for _ in range(2)]
        self.triangle_impulse = wp.zeros(len(wall.faces), dtype=wp.vec3d, device=device)
        self.parity = 0
        self.initial_vertices = verts

    def _call_motion(self, t, shape):
        verts, vel = self.motion(t)
        verts = np.asarray(verts, dtype=np.float64)
        vel = np.asarray(vel, dtype=np.float64)
        if verts.shape != shape or vel.shape != shape:
            raise ValueError(
                f"wall {self.name!r} motion({t}) must return two arrays of shape {shape}, got "
                f"{verts.shape} and {vel.shape}"
            )
        return verts, vel

    def move(self, t):
        verts, vel = self._call_motion(t, self.shape)
        self.vertices.assign(verts)
        self.vertex_velocity.assign(vel)
        self.points.assign(verts.astype(np.float32))
        self.mesh.refit()


class Simulation:
    """Steps a ``Model``. ``time_step`` (s), ``time`` (s), ``step_count``; ``run`` / ``step`` / ``frame``."""

    def __init__(self, model: Model):
        self.model = model
        self.device = model.device
        self.time_step = model.time_step
        self.step_count = 0
        self._opts = model.options
        self._no_attraction = 1 if self._opts.damping == "no_attraction" else 0
        self._rolling = {"none": 0, "edem": 1, "rvd": 2}[self._opts.rolling]
        d = self.device
        n = model.particle_count
        self.n = n
        # items per thread: Warp's CPU back end pays a fixed cost per thread, so CPU threads take chunks
        self.chunk = 64 if wp.get_device(d).is_cpu else 1
        self._chunks = (n + self.chunk - 1) // self.chunk

        def v3(a):
            return wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=wp.vec3d, device=d)

        self.position = v3(model.initial_position)
        self.velocity = v3(model.initial_velocity)
        self.angular_velocity = v3(model.initial_angular_velocity)
        self.force = v3(model.external_force)
        self.torque = wp.zeros(n, dtype=wp.vec3d, device=d)
        self.roll = wp.zeros(n, dtype=wp.float64, device=d)
        self.build_position = wp.zeros(n, dtype=wp.vec3d, device=d)
        # rebuild criterion (kernels.neighbors): per-block displacement ranges since the last build
        self.block_of = wp.zeros(n, dtype=wp.int32, device=d)
        self._blk_lower = wp.full(3 * MAX_BLOCKS, np.inf, dtype=wp.float64, device=d)
        self._blk_upper = wp.full(3 * MAX_BLOCKS, -np.inf, dtype=wp.float64, device=d)
        self._spans = wp.array(SPANS_RESET, dtype=wp.float64, device=d)
        self.block_factor = 1.5  # block width in cut-offs (2 R_max + skin); tuned on the pot drop
        self.overlap_flag = wp.zeros(1, dtype=wp.int32, device=d)
        # bonds
        m = model._bond_alloc
        self.bond_intact = wp.array(
            np.ones(m, dtype=np.int32) if model.bond_count else np.zeros(1, np.int32),
            dtype=wp.int32,
            device=d,
        )
        self.bond_state = wp.zeros(m, dtype=kb.BondState, device=d)  # [F_n, F_t, M_n, M_t] N, N m
        self.bond_ratio = wp.zeros(m, dtype=wp.float64, device=d)
        # walls
        w = max(model.wall_count, 1)
        self.plane_point = v3(model.initial_plane_point)
        self.plane_history = wp.zeros(max(model.plane_count, 1) * n, dtype=wp.vec3d, device=d)
        self.wall_force_acc = wp.zeros(w, dtype=wp.vec3d, device=d)
        self.wall_torque_acc = wp.zeros(w, dtype=wp.vec3d, device=d)
        self.wall_force = wp.zeros(w, dtype=wp.vec3d, device=d)
        self.wall_torque = wp.zeros(w, dtype=wp.vec3d, device=d)
        self.wall_impulse = wp.zeros(w, dtype=wp.vec3d, device=d)
        self.wall_peak_force = wp.zeros(w, dtype=wp.float64, device=d)
        self.wall_peak_normal_force = wp.zeros(w, dtype=wp.float64, device=d)
        self.wall_particle_impulse = wp.zeros(w * n, dtype=wp.vec3d, device=d)
        self.meshes = [
            _MeshWall(wid, wall, n, d) for wid, wall in enumerate(model.walls) if wall.kind == "mesh"
        ]
        # neighbour list
        self.radius_max = float(model.particle_radius.max())
        self.skin = model.neighbor_skin
        self.cell_factor = 1.0  # hash-grid cell width in units of the largest search radius
        self._alloc_neighbors(16)
        self._max_count = wp.zeros(1, dtype=wp.int32, device=d)
        self._max_count_host = self._max_count.numpy() if wp.get_device(d).is_cpu else None
        self.grid = wp.HashGrid(64, 64, 64, device=d, dtype=wp.float64)
        self.rebuild_count = 0
        self._recorded = False
        self._rebuild()
        self._record()
        self._recorded = True
        # on the CPU the block ranges are read and reset through zero-copy views; on CUDA the seven
        # numbers of the verdict are copied each step
        cpu = wp.get_device(d).is_cpu
        self._spans_host = self._spans.numpy() if cpu else None
        self._blk_host = (self._blk_lower.numpy(), self._blk_upper.numpy()) if cpu else None
        self._box = None

    @property
    def time(self) -> float:
        """Simulated time (s) = step_count x time_step."""
        return self.step_count * self.time_step

    # -- neighbour list ------------------------------------------------------------------------
    def _alloc_neighbors(self, cap):
        """Two neighbour buffers (count (n,), partner ids and springs (n * cap,)): a rebuild reads the
        current one and writes the other, carrying the tangential springs over."""
        d, n = self.device, self.n
        self.capacity = cap
        self._nbr = [
            (
                wp.zeros(n, dtype=wp.int32, device=d),
                wp.zeros(n * cap, dtype=wp.int32, device=d),
                wp.zeros(n * cap, dtype=wp.vec3d, device=d),
            )
            for _ in range(2)
        ]
        self._parity = 0

    @property
    def nbr_count(self):
        return self._nbr[self._parity][0]

    @property
    def nbr_index(self):
        return self._nbr[self._parity][1]

    @property
    def nbr_history(self):
        return self._nbr[self._parity][2]

    def _launch_build(self, src_cap, src, dst_cap, dst):
        m = self.model
        self._max_count.zero_()
        wp.launch(
            kn.build_neighbor_list,
            dim=self._chunks,
            device=self.device,
            inputs=[
                self.chunk,
                self.grid.id,
                self.position,
                m.d_radius,
                self.radius_max,
                self.skin,
                dst_cap,
                src_cap,
                *src,
                *dst,
                self._max_count,
            ],
        )
        return int(
            self._max_count_host[0] if self._max_count_host is not None else self._max_count.numpy()[0]
        )

    def _rebuild(self):
        """Rebuild the Verlet list (into the other buffer); grow the capacity when a particle has more
        partners than fit, and then re-record the launches that use the buffers."""
        self.grid.build(points=self.position, radius=self.cell_factor * (2.0 * self.radius_max + self.skin))
        src = self._nbr[self._parity]
        cap = self.capacity
        needed = self._launch_build(cap, src, cap, self._nbr[1 - self._parity])
        if needed <= cap:
            self._parity = 1 - self._parity
        else:
            old_cap = cap
            while cap < needed:
                cap *= 2
            self._alloc_neighbors(cap)
            self._launch_build(old_cap, src, cap, self._nbr[0])
            if self._recorded:
                self._record()
        wp.copy(self.build_position, self.position)
        self._assign_blocks()
        self.rebuild_count += 1

    # -- launches ------------------------------------------------------------------------------
    def _record(self):
        m, d, dt = self.model, self.device, self.time_step
        pt = m.d_pair
        tables = [
            m.material_count,
            pt["e_star"],
            pt["g_star"],
            pt["damping"],
            pt["damping_t"],
            pt["friction"],
            pt["rolling"],
        ]
        common = [dt, self._no_attraction, self._rolling, float(self._opts.max_overlap_ratio)]
        self._cmd_pairs_by_parity = [
            wp.launch(
                kp.sphere_contacts,
                dim=self._chunks,
                device=d,
                record_cmd=True,
                inputs=[
                    self.chunk,
                    self.position,
                    self.velocity,
                    self.angular_velocity,
                    m.d_radius,
                    m.d_inv_mass,
                    m.d_inertia,
                    m.d_material,
                    self.capacity,
                    *self._nbr[parity],
                    *tables,
                    *common,
                    self.force,
                    self.torque,
                    self.roll,
                    self.overlap_flag,
                ],
            )
            for parity in (0, 1)
        ]
        self._cmd_bonds = None
        if m.bond_count:
            self._cmd_bonds = wp.launch(
                kb.bond_forces,
                dim=(m.bond_count + self.chunk - 1) // self.chunk,
                device=d,
                record_cmd=True,
                inputs=[
                    self.chunk,
                    m.bond_count,
                    m.d_bond_pairs,
                    m.d_bond_params,
                    self.position,
                    self.velocity,
                    self.angular_velocity,
                    self.bond_intact,
                    self.bond_state,
                    self.bond_ratio,
                    self.force,
                    self.torque,
                ],
            )
        acc = [self.wall_force_acc, self.wall_torque_acc, self.wall_particle_impulse]
        plane_inputs = [
            self.position,
            self.velocity,
            self.angular_velocity,
            m.d_radius,
            m.d_inv_mass,
            m.d_inertia,
            m.d_material,
            m.plane_count,
            self.plane_point,
            m.d_plane_normal,
            m.d_plane_velocity,
            m.d_plane_material,
            m.d_plane_wall,
            self.plane_history,
            *tables,
            *common,
            self.force,
            self.torque,
            self.roll,
            self.overlap_flag,
            *acc,
        ]
        self._cmd_meshes = []
        for mw in self.meshes:
            tol = 1e-6 * float(m.particle_radius.min())
            cmds = []
            for parity in (0, 1):
                old, new = parity, 1 - parity
                cmds.append(
                    wp.launch(
                        kw.mesh_contacts,
                        dim=self._chunks,
                        device=d,
                        record_cmd=True,
                        inputs=[
                            self.chunk,
                            mw.mesh.id,
                            mw.vertices,
                            mw.vertex_velocity,
                            mw.faces,
                            mw.wid,
                            mw.material,
                            tol,
                            mw.count[old],
                            mw.normal[old],
                            mw.history[old],
                            mw.count[new],
                            mw.normal[new],
                            mw.history[new],
                            self.position,
                            self.velocity,
                            self.angular_velocity,
                            m.d_radius,
                            m.d_inv_mass,
                            m.d_inertia,
                            m.d_material,
                            *tables,
                            *common,
                            self.force,
                            self.torque,
                            self.roll,
                            self.overlap_flag,
                            *acc,
                            mw.triangle_impulse,
                        ],
                    )
                )
            self._cmd_meshes.append(cmds)
        self._cmd_walls = None
        if m.wall_count:
            self._cmd_walls = wp.launch(
                kw.finalize_walls,
                dim=m.wall_count,
                device=d,
                record_cmd=True,
                inputs=[
                    dt,
                    m.d_wall_plane,
                    self.plane_point,
                    m.d_plane_normal,
                    m.d_plane_velocity,
                    self.wall_force_acc,
                    self.wall_torque_acc,
                    self.wall_force,
                    self.wall_torque,
                    self.wall_impulse,
                    self.wall_peak_force,
                    self.wall_peak_normal_force,
                ],
            )
        rng = [self.build_position, self.block_of, self._blk_lower, self._blk_upper]
        if m.plane_count:
            # plane contacts, integration and the displacement range in one sweep
            self._cmd_integrate = wp.launch(
                ki.planes_integrate,
                dim=self._chunks,
                device=d,
                record_cmd=True,
                inputs=[
                    self.chunk,
                    *plane_inputs,
                    float(self._opts.local_damping),
                    m.d_kinematic,
                    m.d_external_force,
                    *rng,
                ],
            )
        else:
            self._cmd_integrate = wp.launch(
                ki.integrate,
                dim=self._chunks,
                device=d,
                record_cmd=True,
                inputs=[
                    self.chunk,
                    dt,
                    float(self._opts.local_damping),
                    m.d_kinematic,
                    m.d_inv_mass,
                    m.d_inertia,
                    m.d_external_force,
                    self.position,
                    self.velocity,
                    self.angular_velocity,
                    self.force,
                    self.torque,
                    self.roll,
                    *rng,
                ],
            )

    @property
    def _cmd_pairs(self):
        return self._cmd_pairs_by_parity[self._parity]

    # -- stepping ------------------------------------------------------------------------------
    def step(self, count: int = 1) -> None:
        """Advance ``count`` steps (no outputs, no stability checks)."""
        for _ in range(int(count)):
            self._step()

    def _step(self):
        t = self.time
        for mw in self.meshes:
            if mw.motion is not None:
                mw.move(t)
        self._cmd_pairs.launch()
        if self._cmd_bonds is not None:
            self._cmd_bonds.launch()
        for k, mw in enumerate(self.meshes):
            self._cmd_meshes[k][mw.parity].launch()
            mw.parity = 1 - mw.parity
        self._cmd_integrate.launch()  # plane walls, integration, displacement range
        if self._cmd_walls is not None:
            self._cmd_walls.launch()  # after every wall contact of the step
        self.step_count += 1
        if self._needs_rebuild():
            self._rebuild()

    def _needs_rebuild(self) -> bool:
        """The verdict of ``kernels.neighbors``'s block criterion for this step; resets the ranges."""
        self._cmd_spans.launch()
        nb3 = 3 * self._block_count
        if self._spans_host is not None:
            out = self._spans_host
            worst, glob = out[0], float(np.sum((out[1:4] - out[4:7]) ** 2))
            out[:] = SPANS_RESET
            self._blk_host[0][:nb3] = np.inf
            self._blk_host[1][:nb3] = -np.inf
        else:
            out = self._spans.numpy()
            worst, glob = out[0], float(np.sum((out[1:4] - out[4:7]) ** 2))
            self._spans.assign(SPANS_RESET)
            self._blk_lower[:nb3].fill_(np.inf)
            self._blk_upper[:nb3].fill_(-np.inf)
        far = self._block_width - 2.0 * self.radius_max
        return bool(worst >= self.skin**2 or glob >= far * far)  # False on NaN: the check reports it

    def _assign_blocks(self):
        """Cut space into blocks of ``block_factor`` cut-offs (at most MAX_BLOCKS) around the particles."""
        x = self.build_position.numpy()
        lo = x.min(axis=0)
        extent = x.max(axis=0) - lo
        width = self.block_factor * (2.0 * self.radius_max + self.skin)
        if not np.all(np.isfinite(extent)):
            extent = np.zeros(3)  # the stability check reports the non-finite state
        while True:
            dims = np.floor(extent / width).astype(np.int64) + 1
            if int(np.prod(dims)) <= MAX_BLOCKS:
                break
            width *= 1.26
        ijk = np.clip(np.floor((x - lo) / width).astype(np.int64), 0, dims - 1)
        self.block_of.assign(((ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]).astype(np.int32))
        self._block_width = float(width)
        self._block_count = int(np.prod(dims))
        self._cmd_spans = wp.launch(
            kn.block_spans,
            dim=self._block_count,
            device=self.device,
            record_cmd=True,
            inputs=[wp.vec3i(*(int(v) for v in dims)), self._blk_lower, self._blk_upper, self._spans],
        )

    # -- outputs -------------------------------------------------------------------------------
    def frame(self) -> Frame:
        """The current state as numpy (interval quantities cover the steps since the last output)."""
        m = self.model
        w, n = m.wall_count, self.n
        peak_normal = self.wall_peak_normal_force.numpy()[:w].copy()
        for wid, kind in enumerate(m.wall_kinds):
            if kind != "plane":
                peak_normal[wid] = np.nan
        nb = m.bond_count
        return Frame(
            time=self.time,
            step=self.step_count,
            particle_position=self.position.numpy().copy(),
            particle_velocity=self.velocity.numpy().copy(),
            particle_angular_velocity=self.angular_velocity.numpy().copy(),
            wall_names=list(m.wall_names),
            wall_force=self.wall_force.numpy()[:w].copy(),
            wall_torque=self.wall_torque.numpy()[:w].copy(),
            wall_impulse=self.wall_impulse.numpy()[:w].copy(),
            wall_peak_force=self.wall_peak_force.numpy()[:w].copy(),
            wall_peak_normal_force=peak_normal,
            wall_particle_impulse=self.wall_particle_impulse.numpy()[: w * n].reshape(w, n, 3).copy(),
            triangle_impulse={mw.name: mw.triangle_impulse.numpy().copy() for mw in self.meshes},
            bond_intact=self.bond_intact.numpy()[:nb].astype(bool),
            bond_stress_ratio=self.bond_ratio.numpy()[:nb].copy(),
        )

    def _reset_interval(self):
        self.wall_peak_force.zero_()
        self.wall_peak_normal_force.zero_()
        self.wall_particle_impulse.zero_()
        for mw in self.meshes:
            mw.triangle_impulse.zero_()

    # -- stability -----------------------------------------------------------------------------
    def _prepare_checks(self, duration):
        m = self.model
        pts = [self.position.numpy()]
        if m.plane_count:
            pts.append(self.plane_point.numpy()[: m.plane_count])
        for mw in self.meshes:
            pts.append(mw.vertices.numpy())
        pts = np.concatenate(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent = max(float(np.linalg.norm(hi - lo)), 10.0 * self.radius_max)
        v = self.velocity.numpy()
        vmax = float(np.linalg.norm(v, axis=1).max())
        for mw in self.meshes:
            vmax = max(vmax, float(np.linalg.norm(mw.vertex_velocity.numpy(), axis=1).max()))
        if m.plane_count:
            vmax = max(vmax, float(np.linalg.norm(m.d_plane_velocity.numpy(), axis=1).max()))
        dyn = ~m.particle_kinematic
        acc = 0.0
        if np.any(dyn):
            acc = float((np.linalg.norm(m.external_force[dyn], axis=1) / m.particle_mass[dyn]).max())
        margin = extent + vmax * duration + 0.5 * acc * duration**2
        self._box = (wp.vec3d(*(lo - margin)), wp.vec3d(*(hi + margin)))
        mass = m.particle_mass[dyn].sum()
        ke0 = self._kinetic_energy()[0]
        self._energy_ref = (
            ke0 + mass * (acc * (extent + margin) + 2.0 * vmax**2) + self._initial_elastic_energy() + 1e-30
        )

    def _initial_elastic_energy(self) -> float:
        """Hertz energy 8/15 E* sqrt(R*) d^(5/2) (J) stored in the overlaps present now (spheres, planes)."""
        m = self.model
        x = self.position.numpy()
        r = m.particle_radius
        e_tab = m.pair_tables["e_star"]
        energy = 0.0
        if self.n > 1:
            # every touching pair is in the current Verlet list (half list, j > i, within r_i + r_j + skin)
            count = self.nbr_count.numpy()
            slots = self.nbr_index.numpy().reshape(self.n, self.capacity)
            listed = np.arange(self.capacity)[None, :] < count[:, None]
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
            d = r - (x - self.plane_point.numpy()[k]) @ w.normal
            d = np.where((d > 0) & (d < 2 * r), d, 0.0)
            e_star = e_tab[m.particle_material, w.material]
            energy += float(np.sum(8.0 / 15.0 * e_star * np.sqrt(r) * d**2.5))
            k += 1
        return energy

    def _kinetic_energy(self):
        m = self.model
        ke = wp.zeros(1, dtype=wp.float64, device=self.device)
        bad = wp.zeros(2, dtype=wp.int32, device=self.device)
        box = self._box or (wp.vec3d(-1e300, -1e300, -1e300), wp.vec3d(1e300, 1e300, 1e300))
        wp.launch(
            ki.diagnostics,
            dim=self.n,
            device=self.device,
            inputs=[
                m.d_kinematic,
                m.d_inv_mass,
                m.d_inertia,
                self.position,
                self.velocity,
                self.angular_velocity,
                box[0],
                box[1],
                ke,
                bad,
            ],
        )
        return float(ke.numpy()[0]), bad.numpy()

    def _check(self):
        ke, bad = self._kinetic_energy()
        overlap = int(self.overlap_flag.numpy()[0])
        m = self.model
        dt_info = (
            f"dt = {self.time_step:.3g} s is {self.time_step / m.rayleigh_time_step:.2f} x the Rayleigh "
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
                f"overlap too deep: a contact overlapped more than {self._opts.max_overlap_ratio} x R*; "
                f"likely time step too large or impact too hard for the stiffness: {dt_info}"
            )
        elif not math.isfinite(ke) or ke > 100.0 * self._energy_ref:
            cause = (
                f"kinetic energy blow-up: {ke:.3g} J against at most {self._energy_ref:.3g} J available; "
                f"likely time step too large: {dt_info}"
            )
        elif bad[1]:
            k = bad[1] - 1
            cause = (
                f"particle left the domain: sphere {k} at {self.position.numpy()[k].tolist()} m is outside "
                f"the box around the initial scene and walls; likely time step too large ({dt_info}) or "
                "a wall is missing"
            )
        if cause is not None:
            raise SimulationUnstable(
                f"simulation unstable at step {self.step_count} (t = {self.time:.6g} s): {cause}",
                self.step_count,
                self.time,
                cause.split(":")[0],
            )

    # -- run -----------------------------------------------------------------------------------
    def run(
        self, duration: float, output_interval: float, observers=(), progress=None, keep_frames: bool = True
    ) -> list[Frame]:
        """Run for ``duration`` s, emitting a frame every ``output_interval`` s (and at the start and the
        end). Observers get on_output(frame), and on_start(sim) / on_finish(sim) where they define them;
        ``progress(sim_time,
        duration, steps_per_second)`` is called at most about four times a second. Returns the frames,
        or an empty list with ``keep_frames=False`` (long runs whose observers stream the frames to disk
        would otherwise hold every particle state in memory)."""
        if not (duration >= 0.0 and math.isfinite(duration)):
            raise ValueError(f"duration must be a finite number >= 0 s, got {duration!r}")
        if not (output_interval > 0.0 and math.isfinite(output_interval)):
            raise ValueError(f"output_interval must be a finite number > 0 s, got {output_interval!r}")
        dt = self.time_step
        n_steps = int(round(duration / dt))
        every = max(1, int(round(output_interval / dt)))
        check_every = int(self._opts.check_interval)
        self._prepare_checks(duration)
        frames = []

        def emit():
            self._check()
            fr = self.frame()
            if keep_frames:
                frames.append(fr)
            for o in observers:
                o.on_output(fr)
            self._reset_interval()

        for o in observers:
            if hasattr(o, "on_start"):
                o.on_start(self)
        emit()
        t0 = _time.perf_counter()
        last_report = t0
        for s in range(1, n_steps + 1):
            self._step()
            if s % every == 0 or s == n_steps:
                emit()
            elif s % check_every == 0:
                self._check()
            if progress is not None and s % 32 == 0:
                now = _time.perf_counter()
                if now - last_report >= 0.25:
                    progress(s * dt, duration, s / (now - t0))
                    last_report = now
        if progress is not None:
            el = _time.perf_counter() - t0
            progress(n_steps * dt, duration, n_steps / el if el > 0 else 0.0)
        for o in observers:
            if hasattr(o, "on_finish"):
                o.on_finish(self)
        return frames
