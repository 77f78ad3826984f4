"""Time integration (semi-implicit Euler, as EDEM) and the stability diagnostics.

``integrate``: dynamic spheres get v += F/m dt, w += T/I dt, then the EDEM standard rolling torque
(magnitude ``roll[i]`` = sum of mu_r F_n R_i over contacts, N m) removes spin along that new spin,
at most down to zero (it never reverses the spin in a step, and holds a sphere whose torques stay below
it at rest, independently of dt); x += v dt. Kinematic spheres
keep their velocity and angular velocity and move with it. Afterwards the force is reset to the
constant external force (gravity included, N), torque and ``roll`` to zero.

``local_damping`` alpha (0 = off, EDEM has none) is Cundall's local non-viscous damping of PFC: each
component of force and torque is reduced by alpha |F_k| sign(v_k), for quasi-static loading.

``planes_integrate`` does the plane-wall contacts of a sphere and then integrates it, in one pass. Like
every per-particle kernel here, a thread handles ``chunk`` consecutive spheres (64 on the CPU, where Warp
copies the argument struct per thread; 1 on CUDA).
"""

import warp as wp

from kernels.contact import hertz_mindlin, rvd_torque

wp.set_module_options({"enable_backward": False})

f64 = wp.float64


@wp.func
def damp(f: wp.vec3d, v: wp.vec3d, alpha: wp.float64):
    out = f
    for k in range(3):
        if v[k] > f64(0.0):
            out[k] = f[k] - alpha * wp.abs(f[k])
        elif v[k] < f64(0.0):
            out[k] = f[k] + alpha * wp.abs(f[k])
    return out


@wp.func
def advance(
    v: wp.vec3d,
    w_old: wp.vec3d,
    f: wp.vec3d,
    t: wp.vec3d,
    r: wp.float64,
    inv_mass: wp.float64,
    inertia: wp.float64,
    dt: wp.float64,
    local_damping: wp.float64,
):
    """New (velocity, angular velocity) of a dynamic sphere (values only: Warp passes arrays to
    functions by value, so the kernels below do their own loads and stores)."""
    if local_damping > f64(0.0):
        f = damp(f, v, local_damping)
        t = damp(t, w_old, local_damping)
    v_new = v + f * (inv_mass * dt)
    w = w_old + t * (dt / inertia)
    if r > f64(0.0):
        # against the spin the step would give, at most down to zero: a sphere whose contact torques
        # stay below the rolling resistance does not turn at all (applied against the old spin instead,
        # a resting sphere would alternate between 0 and T dt / I, creeping at a rate proportional to dt)
        spin = wp.length(w)
        if spin > f64(0.0):
            w = w * (wp.max(spin - r * dt / inertia, f64(0.0)) / spin)
    return v_new, w


@wp.kernel
def integrate(
    chunk: wp.int32,
    dt: wp.float64,
    local_damping: wp.float64,
    kinematic: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=wp.float64),
    inertia: wp.array(dtype=wp.float64),
    external_force: wp.array(dtype=wp.vec3d),
    position: wp.array(dtype=wp.vec3d),
    velocity: wp.array(dtype=wp.vec3d),
    angular_velocity: wp.array(dtype=wp.vec3d),
    force: wp.array(dtype=wp.vec3d),
    torque: wp.array(dtype=wp.vec3d),
    roll: wp.array(dtype=wp.float64),
    build_position: wp.array(dtype=wp.vec3d),
    block: wp.array(dtype=wp.int32),
    lower: wp.array(dtype=wp.float64),
    upper: wp.array(dtype=wp.float64),
):
    """Advance each sphere one step, reset its force sums, and add its displacement since the last
    neighbour build to the componentwise range [lower, upper] of its block (see ``kernels.neighbors``)."""
    n_items = position.shape[0]
    start = wp.tid() * chunk
    for i in range(start, wp.min(start + chunk, n_items)):
        v = velocity[i]
        if kinematic[i] == 0:
            v, w = advance(
                v,
                angular_velocity[i],
                force[i],
                torque[i],
                roll[i],
                inv_mass[i],
                inertia[i],
                dt,
                local_damping,
            )
            velocity[i] = v
            angular_velocity[i] = w
        x = position[i] + v * dt
        position[i] = x
        force[i] = external_force[i]
        torque[i] = wp.vec3d(f64(0.0), f64(0.0), f64(0.0))
        roll[i] = f64(0.0)
        d = x - build_position[i]
        base = 3 * block[i]
        for k in range(3):
            wp.atomic_min(lower, base + k, d[k])
            wp.atomic_max(upper, base + k, d[k])


@wp.kernel
def planes_integrate(
    chunk: wp.int32,
    position: wp.array(dtype=wp.vec3d),
    velocity: wp.array(dtype=wp.vec3d),
    angular_velocity: wp.array(dtype=wp.vec3d),
    radius: wp.array(dtype=wp.float64),
    inv_mass: wp.array(dtype=wp.float64),
    inertia: wp.array(dtype=wp.float64),
    material: wp.array(dtype=wp.int32),
    plane_count: wp.int32,
    plane_point: wp.array(dtype=wp.vec3d),
    plane_normal: wp.array(dtype=wp.vec3d),
    plane_velocity: wp.array(dtype=wp.vec3d),
    plane_material: wp.array(dtype=wp.int32),
    plane_wall: wp.array(dtype=wp.int32),
    plane_history: wp.array(dtype=wp.vec3d),
    material_count: wp.int32,
    pair_e_star: wp.array(dtype=wp.float64),
    pair_g_star: wp.array(dtype=wp.float64),
    pair_damping: wp.array(dtype=wp.float64),
    pair_damping_t: wp.array(dtype=wp.float64),
    pair_friction: wp.array(dtype=wp.float64),
    pair_rolling: wp.array(dtype=wp.float64),
    dt: wp.float64,
    no_attraction: wp.int32,
    rolling_mode: wp.int32,
    max_overlap_ratio: wp.float64,
    force: wp.array(dtype=wp.vec3d),
    torque: wp.array(dtype=wp.vec3d),
    roll: wp.array(dtype=wp.float64),
    overlap_flag: wp.array(dtype=wp.int32),
    wall_force_acc: wp.array(dtype=wp.vec3d),
    wall_torque_acc: wp.array(dtype=wp.vec3d),
    wall_particle_impulse: wp.array(dtype=wp.vec3d),
    local_damping: wp.float64,
    kinematic: wp.array(dtype=wp.int32),
    external_force: wp.array(dtype=wp.vec3d),
    build_position: wp.array(dtype=wp.vec3d),
    block: wp.array(dtype=wp.int32),
    lower: wp.array(dtype=wp.float64),
    upper: wp.array(dtype=wp.float64),
):
    """Plane-wall contacts (see ``kernels.walls``) and integration of each sphere in one pass: nothing
    else needs the plane forces before the sphere moves, so this saves a sweep over the arrays."""
    n_items = position.shape[0]
    start = wp.tid() * chunk
    for i in range(start, wp.min(start + chunk, n_items)):
        n_particles = position.shape[0]
        xi = position[i]
        vi = velocity[i]
        wi = angular_velocity[i]
        ri = radius[i]
        f_i = force[i]
        t_i = torque[i]
        roll_i = roll[i]
        zero = wp.vec3d(f64(0.0), f64(0.0), f64(0.0))
        for p in range(plane_count):
            slot = p * n_particles + i
            nrm = plane_normal[p]
            dist = wp.dot(xi - plane_point[p], nrm)
            overlap = ri - dist
            if overlap <= f64(0.0) or dist <= f64(-1.0) * ri or inv_mass[i] <= f64(0.0):
                if overlap > f64(-1.0) * ri:  # near the plane: its spring may be set
                    plane_history[slot] = zero
                continue
            if overlap > max_overlap_ratio * ri:
                overlap_flag[0] = 1
            arm = wp.max(dist, f64(0.0))
            v_rel = vi - wp.cross(wi, nrm) * arm - plane_velocity[p]
            pm = material[i] * material_count + plane_material[p]
            f, h, f_n = hertz_mindlin(
                nrm,
                overlap,
                v_rel,
                plane_history[slot],
                ri,
                f64(1.0) / inv_mass[i],
                pair_e_star[pm],
                pair_g_star[pm],
                pair_damping[pm],
                pair_damping_t[pm],
                pair_friction[pm],
                dt,
                no_attraction,
            )
            plane_history[slot] = h
            t = wp.cross(nrm * (f64(-1.0) * arm), f)
            mu_r = pair_rolling[pm]
            if rolling_mode == 1 and mu_r > f64(0.0) and f_n > f64(0.0):
                roll_i = roll_i + mu_r * f_n * arm
            elif rolling_mode == 2 and mu_r > f64(0.0) and f_n > f64(0.0):
                t = t + rvd_torque(wi, nrm, mu_r * f_n * ri, inertia[i], dt)
            f_i = f_i + f
            t_i = t_i + t
            w = plane_wall[p]
            c = xi - nrm * dist
            wp.atomic_sub(wall_force_acc, w, f)
            wp.atomic_sub(wall_torque_acc, w, wp.cross(c, f))
            wp.atomic_sub(wall_particle_impulse, w * n_particles + i, f * dt)
        v = vi
        if kinematic[i] == 0:
            v, w_new = advance(vi, wi, f_i, t_i, roll_i, inv_mass[i], inertia[i], dt, local_damping)
            velocity[i] = v
            angular_velocity[i] = w_new
        x = xi + v * dt
        position[i] = x
        force[i] = external_force[i]
        torque[i] = zero
        roll[i] = f64(0.0)
        d = x - build_position[i]
        base = 3 * block[i]
        for k in range(3):
            wp.atomic_min(lower, base + k, d[k])
            wp.atomic_max(upper, base + k, d[k])


@wp.kernel
def diagnostics(
    kinematic: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=wp.float64),
    inertia: wp.array(dtype=wp.float64),
    position: wp.array(dtype=wp.vec3d),
    velocity: wp.array(dtype=wp.vec3d),
    angular_velocity: wp.array(dtype=wp.vec3d),
    box_lower: wp.vec3d,
    box_upper: wp.vec3d,
    kinetic_energy: wp.array(dtype=wp.float64),
    bad: wp.array(dtype=wp.int32),
):
    """kinetic_energy[0] += translational + rotational energy (J) of dynamic spheres;
    bad[0] = 1 + index of a sphere with a non-finite state, bad[1] = 1 + index of one outside the box."""
    i = wp.tid()
    x = position[i]
    v = velocity[i]
    w = angular_velocity[i]
    s = wp.dot(x, x) + wp.dot(v, v) + wp.dot(w, w)
    if not wp.isfinite(s):
        wp.atomic_max(bad, 0, i + 1)
        return
    for k in range(3):
        if x[k] < box_lower[k] or x[k] > box_upper[k]:
            wp.atomic_max(bad, 1, i + 1)
    if kinematic[i] == 0:
        e = f64(0.5) * wp.dot(v, v) / inv_mass[i] + f64(0.5) * inertia[i] * wp.dot(w, w)
        wp.atomic_add(kinetic_energy, 0, e)
