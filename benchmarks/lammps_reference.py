"""LAMMPS reference for the pot-drop benchmark: the same bonded particles, run in LAMMPS on one MPI rank.

`run_lammps_pot` takes the particles and bonds that our Warp engine runs (``benchmarks/pot_drop.py``) and
runs them in LAMMPS (pip package ``lammps[mpi]``, GRANULAR + BPM packages, ``units si``) so the benchmark
can print both codes' throughput and peak plate force side by side. ``python benchmarks/lammps_reference.py``
validates the set-up on closed-form cases and times the R = 1 mm pot (7641 particles, 21544 bonds).

LAMMPS model used (everything in SI units)
------------------------------------------
- ``atom_style bpm/sphere``, ``fix nve/bpm/sphere`` (integrates position, velocity, spin and orientation;
  the bond model needs the orientation quaternion), ``fix gravity``.
- Contact: ``pair_style granular`` with ``hertz/material E e nu``, ``damping coeff_restitution``,
  ``tangential mindlin NULL x_t mu_s``, ``rolling sds k_roll gamma_roll mu_roll``.
- Plate: ``fix wall/gran granular`` (same sub-models) ``zplane plate_z NULL contacts``; the plate force of
  each step is the sum of column 4 (f_z of the wall on each particle) of the ``contacts`` per-atom array,
  stored every step by ``fix vector 1``, so the peak is the maximum over every step (EDEM's "instantaneous"
  measurement model).
- Bonds: ``bond_style bpm/rotational overlay/pair yes smooth no break yes`` with
  ``special_bonds lj/coul 1 1 1`` (contact forces act between bonded particles too, in parallel with the
  bond, as in EDEM), no bond damping.

Conversions (what we pass, from EDEM's inputs)
----------------------------------------------
Contact, per pair of materials (EDEM, docs/architecture.md, physics):
  E = 2 G (1 + nu);  1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j;
  1/G* = 2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j.
- Pot-pot: LAMMPS mixes one material with itself exactly like this (``mix_stiffnessE`` /
  ``mix_stiffnessG``), so we pass the pot's own E and nu.
- Pot-plate: ``fix wall/gran`` knows only the wall's E_w, nu_w and uses E* = E_w / (2(1-nu_w^2)), G* = E_w /
  (4(2-nu_w)(1+nu_w)) (a wall of the particle's material). We solve these two equations for the (E_w, nu_w)
  that give EDEM's pot-steel E* and G*: with r = G*/E*, nu_w = (1 - 4r)/(1 - 2r), E_w = 2(1-nu_w^2) E*.
- Normal damping: ``coeff_restitution`` gives eta_n = sqrt(3/2) 2 sqrt(5/6) beta' sqrt(m* F_ne/delta) with
  beta' = -ln e / sqrt(ln^2 e + pi^2); for Hertz F_ne/delta = (2/3) S_n, so eta_n = 2 sqrt(5/6) beta'
  sqrt(S_n m*): identical to EDEM's (EDEM writes beta = ln e / sqrt(...) < 0 and a minus sign in front). The
  total normal force may turn attractive at the end of a contact (no ``limit_damping``), as in EDEM's
  default.
- Tangential: ``mindlin NULL`` uses S_t = 8 G* a (a = sqrt(R* delta)), as EDEM. Its damping is x_t * eta_n;
  EDEM's is 2 sqrt(5/6) beta sqrt(S_t m*), so x_t = sqrt(S_t / S_n) = sqrt(4 G*/E*) (0.875 pot-pot, the same
  pot-steel). Coulomb limit: LAMMPS caps spring + damping at mu_s |F_n| with F_n the total (elastic +
  damping) normal force and truncates the spring to it; EDEM does not document which F_n it uses.
- Rolling: see the differences below; mu_roll = mu_r R_i / R_eff (2 mu_r pot-pot, mu_r pot-plate).

Bonds, with A = pi R_B^2, J = pi R_B^4 / 2, I = J / 2 (EDEM's k_n, k_t in N/m^3, sigma_c, tau_c in Pa):
  k_r   = k_n A            [N/m]       (EDEM: F_n = k_n A (r - r0))
  k_s   = k_t A            [N/m]       (EDEM: F_t = k_t A u_t)
  k_tw  = k_t J            [N m/rad]   (EDEM: dM_n = -w_n k_t J dt, so M_n = k_t J psi)
  k_b   = k_n I            [N m/rad]   (EDEM: dM_t = -w_t k_n (J/2) dt, so M_t = k_n I theta)
  F_r,c = sigma_c A        [N]         (pure tension)
  F_s,c = tau_c A          [N]         (pure shear)
  T_b,c = sigma_c I / R_B  [N m]       (pure bending: |M_t| R_B / I = sigma_c)
  T_t,c = tau_c J / R_B    [N m]       (pure twisting: |M_n| R_B / J = tau_c)
``bond_coeff`` order in this LAMMPS version (read from src/BPM/bond_bpm_rotational.cpp ``coeff()``, and
checked by ``validate_bond_break_order``):
  k_r k_s k_tw k_b F_r,c F_s,c T_t,c T_b,c gamma_n gamma_s gamma_r gamma_t.

Where LAMMPS differs from EDEM's Hertz-Mindlin with bonding (explains peak-force differences)
--------------------------------------------------------------------------------------------
1. Bond kinematics. EDEM (Potyondy-Cundall parallel bond) integrates forces and moments incrementally from
   relative velocities at the contact point (dF = -v k A dt, dM = -w k J dt), in the current frame.
   bpm/rotational (Wang 2009, Wang & Mora 2009) computes them in total form from the deviation of the bond
   from its reference state in the particles' body frames: F_r = k_r (r - r0) (same as EDEM), shear from the
   angle gamma between the reference and current bond direction seen from particle 2 (F_s = k_s r gamma)
   plus a share of the relative rotation (-k_s r theta / 2), bending and twisting from the X'Y'Z'
   decomposition of the relative rotation (T_b = k_b theta, T_t = k_tw psi). Axial response is identical;
   shear and bending agree to first order in small rotations and differ at large ones (and LAMMPS's shear
   force carries a torque r F_s / 2 on each particle, EDEM's R_i F_s).
2. Breaking. EDEM breaks a bond when EITHER sigma = -F_n/A + |M_t| R_B / I > sigma_c OR tau = |F_t|/A +
   |M_n| R_B / J > tau_c. LAMMPS breaks it when the SUM B = F_r/F_r,c + |F_s|/F_s,c + |T_b|/T_b,c +
   |T_t|/T_t,c >= 1, i.e. sigma/sigma_c + tau/tau_c >= 1 with the conversions above: the same in pure
   tension, shear, bending or twisting, but under combined loading LAMMPS breaks earlier (by up to a factor
   2 in load when sigma/sigma_c = tau/tau_c), and compression (F_r < 0) lowers B and so delays shear
   failure, which EDEM's shear criterion ignores. By default bpm/rotational also multiplies the bond forces
   by (1 - B^4), softening the bond before it breaks; we switch this off (``smooth no``) because EDEM's bond
   is linear up to failure (``smooth_breaking=True`` puts it back).
3. Contact between bonded particles: both codes add the Hertz-Mindlin contact in parallel with the bond
   whenever the bonded spheres overlap (``overlay/pair yes``). Differences: EDEM detects contacts with the
   contact radius (larger than the physical radius) but computes Hertz forces from the physical overlap, so
   the two agree on forces. LAMMPS's granular history (tangential and rolling springs) of a bonded pair
   starts when they first overlap, as in EDEM.
4. Rolling friction. EDEM's standard model (type A) applies a constant torque -mu_r F_n R_i w/|w| (limited
   so it never reverses the spin). LAMMPS has no such model; ``rolling sds`` is a spring-dashpot-slider on
   the relative rolling displacement, torque R_eff n x F_r with |F_r| <= mu_roll F_n. We set mu_roll = mu_r
   R_i / R_eff so the sliding (limit) torque equals EDEM's, make the spring as stiff as the time step allows
   (k_roll R_eff^2 / I = (0.2 / dt)^2, I = 2/5 m R^2 of the particle) and critically damped, so the torque
   reaches the limit within a few steps: the closest SDS gets to type A. It still differs: below the limit
   the torque is elastic (it can push back, and it acts on relative, not absolute, spin), and pair rolling
   is measured on the relative spin of the two particles where EDEM uses each particle's own spin.
   Measured on the R = 1 mm benchmark pot: peak plate force 21.00 N (at 2.24 ms) with rolling friction,
   19.22 N without it (then the first-impact spike at 0.06 ms is the peak; the 2.2 ms peak falls to 16.1 N),
   20.73 N with a 16x softer rolling spring. Side by side with our Warp engine (``pot_drop.py``, same
   particles, bonds and time step, 2026-12-12): 20.19 N (engine, EDEM type A) vs 21.00 N (LAMMPS, SDS),
   -3.8 %; with rolling friction off in both, 19.2217 N vs 19.2212 N (0.003 %). The rolling formulation is
   the difference that moves the peak: check it first when the engine's peak departs from LAMMPS's.
5. Integration. LAMMPS uses velocity Verlet with the orientation integrated by Richardson iteration; the
   tangential history is rotated into the current tangent plane and rescaled to keep its length (Luding
   2008); EDEM's exact scheme is not published. Both are second-order effects at 10 % of the Rayleigh step.
6. Neighbour list. LAMMPS uses a Verlet list with a skin (``neighbor_skin``, default 0.5 R: in a
   simple-cubic lattice of touching spheres this keeps the 6 face neighbours and excludes the 2.83 R
   diagonals) rebuilt when any particle moved more than half the skin; it changes speed, not results.
"""

from __future__ import annotations

import argparse
import ctypes
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

DEFAULT_POT = {"shear_modulus": 1.35e6, "poisson": 0.38}
DEFAULT_STEEL = {"shear_modulus": 8.2e10, "poisson": 0.28}
DEFAULT_POT_POT = {"restitution": 0.325, "static_friction": 0.89, "rolling_friction": 0.40}
DEFAULT_POT_STEEL = {"restitution": 0.225, "static_friction": 0.79, "rolling_friction": 0.35}
DEFAULT_BOND = {
    "normal_stiffness": 0.85e6,
    "shear_stiffness": 0.85e6,
    "normal_strength": 2.25e4,
    "shear_strength": 2.25e4,
    "radius": 1.542e-3,
}
#: The paper's pot (docs/architecture.md, reference test): square frustum, narrow face down; metres, kg.
POT_TOP_EDGE = 0.050
POT_BOTTOM_EDGE = 0.022
POT_HEIGHT = 0.050
POT_MASS = 19.75e-3

# Rolling spring: k_roll R_eff^2 / I = (ROLLING_OMEGA_DT / dt)^2 (see the module docstring, difference 4).
ROLLING_OMEGA_DT = 0.2
# Hertz elastic impact of a sphere on a rigid plane: contact time = HERTZ_CONTACT_TIME_FACTOR * delta_max / v,
# the integral 2 * int_0^1 dx / sqrt(1 - x^2.5) (Johnson, Contact Mechanics, section 11.4).
HERTZ_CONTACT_TIME_FACTOR = 2.9432


class LammpsUnavailable(RuntimeError):
    """The ``lammps`` Python package (pip ``lammps[mpi]``) or its MPI library cannot be loaded."""


_LAMMPS_MODULE = None


def _lammps_module():
    """Import the ``lammps`` package, first loading the MPICH library that the pip wheel links against.

    The ``lammps[mpi]`` wheel's ``liblammps.so`` needs ``libmpi.so.12``, which the ``mpich`` wheel installs in
    ``<venv>/lib``, a folder the dynamic loader does not search; we load it by absolute path with RTLD_GLOBAL.
    """
    global _LAMMPS_MODULE
    if _LAMMPS_MODULE is not None:
        return _LAMMPS_MODULE
    for folder in (Path(sys.prefix) / "lib", Path(sys.base_prefix) / "lib"):
        candidate = folder / "libmpi.so.12"
        if candidate.exists():
            ctypes.CDLL(str(candidate), mode=ctypes.RTLD_GLOBAL)
            break
    try:
        import lammps
    except ImportError as exc:
        raise LammpsUnavailable(f"LAMMPS is not installed: pip install 'lammps[mpi]' ({exc})") from exc
    try:
        probe = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except OSError as exc:
        raise LammpsUnavailable(f"LAMMPS is installed but its library cannot be loaded: {exc}") from exc
    missing = {"GRANULAR", "BPM"} - set(probe.installed_packages)
    probe.close()
    if missing:
        raise LammpsUnavailable(f"this LAMMPS build lacks the packages {sorted(missing)}")
    _LAMMPS_MODULE = lammps
    return lammps


def lammps_available() -> bool:
    """True when LAMMPS with the GRANULAR and BPM packages can be loaded from Python."""
    try:
        _lammps_module()
    except LammpsUnavailable:
        return False
    return True


# ----------------------------------------------------------------------------------------------------------
# Parameter conversions (pure functions, SI units)
# ----------------------------------------------------------------------------------------------------------


def youngs_modulus(shear_modulus: float, poisson: float) -> float:
    """Young's modulus E = 2 G (1 + nu) in Pa from the shear modulus G (Pa) and Poisson's ratio nu."""
    return 2.0 * shear_modulus * (1.0 + poisson)


def effective_moduli(mat_i: Mapping[str, float], mat_j: Mapping[str, float]) -> tuple[float, float]:
    """EDEM's effective moduli (E*, G*) in Pa of a contact between two materials ({'shear_modulus',
    'poisson'}).

    1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j, 1/G* = (2-nu_i)/G_i + (2-nu_j)/G_j
    (docs/architecture.md, physics).
    """
    e_i = youngs_modulus(mat_i["shear_modulus"], mat_i["poisson"])
    e_j = youngs_modulus(mat_j["shear_modulus"], mat_j["poisson"])
    e_star = 1.0 / ((1.0 - mat_i["poisson"] ** 2) / e_i + (1.0 - mat_j["poisson"] ** 2) / e_j)
    g_star = 1.0 / (
        (2.0 - mat_i["poisson"]) / mat_i["shear_modulus"] + (2.0 - mat_j["poisson"]) / mat_j["shear_modulus"]
    )
    return e_star, g_star


def wall_equivalent_material(e_star: float, g_star: float) -> tuple[float, float]:
    """The (E_w [Pa], nu_w) for ``fix wall/gran hertz/material`` that give the moduli e_star, g_star (Pa).

    LAMMPS's wall contact uses E* = E_w / (2(1-nu_w^2)) and G* = E_w / (4(2-nu_w)(1+nu_w)). With r = G*/E*
    these give r = (1-nu_w) / (2(2-nu_w)), so nu_w = (1-4r)/(1-2r) and E_w = 2(1-nu_w^2) E*.
    """
    r = g_star / e_star
    nu_w = (1.0 - 4.0 * r) / (1.0 - 2.0 * r)
    if not -1.0 < nu_w < 0.5:
        raise ValueError(
            f"pot-plate moduli E*={e_star:g} Pa, G*={g_star:g} Pa give a wall Poisson ratio {nu_w:g} "
            "outside (-1, 0.5); fix wall/gran cannot represent this pair"
        )
    return 2.0 * (1.0 - nu_w**2) * e_star, nu_w


def tangential_damping_ratio(e_star: float, g_star: float) -> float:
    """LAMMPS's x_gamma,t = eta_t/eta_n giving EDEM's tangential damping: sqrt(S_t/S_n) = sqrt(4 G*/E*)."""
    return math.sqrt(4.0 * g_star / e_star)


def bond_coefficients(bond: Mapping[str, float]) -> dict[str, float]:
    """Convert EDEM parallel-bond parameters to bpm/rotational coefficients (see the module docstring).

    bond: normal_stiffness, shear_stiffness (N/m^3), normal_strength, shear_strength (Pa), radius (m). Returns
    k_r, k_s (N/m), k_twist, k_bend (N m/rad), f_r_crit, f_s_crit (N), t_twist_crit, t_bend_crit (N m), and
    the section properties area (m^2), polar (J, m^4), inertia (I, m^4).
    """
    for key in ("normal_stiffness", "shear_stiffness", "normal_strength", "shear_strength", "radius"):
        if not (key in bond and float(bond[key]) > 0.0 and math.isfinite(float(bond[key]))):
            raise ValueError(f"bond.{key} must be a finite number > 0, got {bond.get(key)!r}")
    r_b = float(bond["radius"])
    area = math.pi * r_b**2
    polar = math.pi * r_b**4 / 2.0
    inertia = polar / 2.0
    k_n, k_t = float(bond["normal_stiffness"]), float(bond["shear_stiffness"])
    sigma_c, tau_c = float(bond["normal_strength"]), float(bond["shear_strength"])
    return {
        "k_r": k_n * area,
        "k_s": k_t * area,
        "k_twist": k_t * polar,
        "k_bend": k_n * inertia,
        "f_r_crit": sigma_c * area,
        "f_s_crit": tau_c * area,
        "t_twist_crit": tau_c * polar / r_b,
        "t_bend_crit": sigma_c * inertia / r_b,
        "area": area,
        "polar": polar,
        "inertia": inertia,
    }


def rayleigh_time_step(radius: float, density: float, shear_modulus: float, poisson: float) -> float:
    """Rayleigh time step in s: pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (radius m, density kg/m^3, G Pa)."""
    return math.pi * radius * math.sqrt(density / shear_modulus) / (0.1631 * poisson + 0.8766)


def pot_particle_density(radii: np.ndarray, pot_mass: float = POT_MASS) -> float:
    """Particle density in kg/m^3 that gives the packed spheres (radii (n,) m) the pot's mass (kg)."""
    return pot_mass / float(np.sum(4.0 / 3.0 * np.pi * np.asarray(radii, dtype=float) ** 3))


def simple_cubic_frustum(
    particle_radius: float,
    top_edge: float = POT_TOP_EDGE,
    bottom_edge: float = POT_BOTTOM_EDGE,
    height: float = POT_HEIGHT,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The simple-cubic pot of docs/interfaces.md section 3, built here so this module runs on its own.

    Centres at x, y = i 2R (a node on the axis), z = (k + 1/2) 2R above the narrow bottom face (z = 0); a
    sphere is kept when it lies wholly inside the square frustum (edges in m, narrow face down). Bonds join
    touching spheres. Returns positions (n,3) m, radii (n,) m, bond_pairs (m,2) int64 with i < j.
    """
    if not particle_radius > 0.0:
        raise ValueError(f"particle_radius must be > 0 m, got {particle_radius!r}")
    r = float(particle_radius)
    slope = (top_edge - bottom_edge) / (2.0 * height)  # half-width grows by `slope` per metre of height
    cos_side = 1.0 / math.sqrt(1.0 + slope**2)
    spacing = 2.0 * r
    n_xy = int(math.ceil(top_edge / 2.0 / spacing)) + 1
    n_z = int(math.floor(height / spacing))
    grid = np.arange(-n_xy, n_xy + 1, dtype=float) * spacing
    zs = (np.arange(n_z, dtype=float) + 0.5) * spacing
    x, y, z = np.meshgrid(grid, grid, zs, indexing="ij")
    x, y, z = x.ravel(), y.ravel(), z.ravel()
    half_width = bottom_edge / 2.0 + slope * z
    eps = 1e-12 * r
    inside = ((half_width - np.abs(x)) * cos_side >= r - eps) & (
        (half_width - np.abs(y)) * cos_side >= r - eps
    )
    inside &= (z - r >= -eps) & (z + r <= height + eps)
    positions = np.stack([x[inside], y[inside], z[inside]], axis=1)
    keys = {tuple(k): i for i, k in enumerate(np.rint(positions / spacing * 2.0).astype(np.int64))}
    pairs = []
    for i, k in enumerate(np.rint(positions / spacing * 2.0).astype(np.int64)):
        for axis in range(3):
            nb = k.copy()
            nb[axis] += 2
            j = keys.get(tuple(nb))
            if j is not None:
                pairs.append((min(i, j), max(i, j)))
    bond_pairs = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    return positions, np.full(len(positions), r), bond_pairs


def pot_lattice(particle_radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The benchmark pot at particle_radius (m): ``geometry.fill_solid`` when it exists, else
    `simple_cubic_frustum`.

    Both follow the same rule (docs/interfaces.md section 3); returns positions (n,3) m, radii (n,) m,
    bond_pairs (m,2), with the narrow face at z = 0.
    """
    try:
        from geometry import fill_solid, primitives
    except ImportError:
        return simple_cubic_frustum(particle_radius)
    solid = primitives.frustum(top_edge=POT_TOP_EDGE, bottom_edge=POT_BOTTOM_EDGE, height=POT_HEIGHT)
    pk = fill_solid(
        solid,
        particle_radius=particle_radius,
        packing="simple_cubic",
        contact_radius=1.05 * particle_radius,
        seed=0,
    )
    return np.asarray(pk.positions, float), np.asarray(pk.radii, float), np.asarray(pk.bond_pairs, np.int64)


# ----------------------------------------------------------------------------------------------------------
# LAMMPS scene
# ----------------------------------------------------------------------------------------------------------


def _check_inputs(positions, radii, bond_pairs, particle_density, time_step, duration, output_every):
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0 or not np.all(np.isfinite(pos)):
        raise ValueError(f"positions must be a finite (n,3) array in m with n >= 1, got shape {pos.shape}")
    rad = np.broadcast_to(np.asarray(radii, dtype=float), (len(pos),)).copy()
    if not np.all(rad > 0.0) or not np.all(np.isfinite(rad)):
        raise ValueError("radii must be finite and > 0 m")
    pairs = np.asarray(bond_pairs, dtype=np.int64).reshape(-1, 2)
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= len(pos) or np.any(pairs[:, 0] == pairs[:, 1])):
        raise ValueError(f"bond_pairs must index two different particles in [0, {len(pos) - 1}]")
    if len(np.unique(np.sort(pairs, axis=1), axis=0)) != len(pairs):
        raise ValueError("bond_pairs must not list a pair twice (in either order)")
    checked = {}
    for name, value in (
        ("particle_density", particle_density),
        ("time_step", time_step),
        ("duration", duration),
        ("output_every", 1.0 if output_every is None else output_every),
    ):
        try:
            checked[name] = float(value)
        except (TypeError, ValueError):
            checked[name] = float("nan")
        if not (math.isfinite(checked[name]) and checked[name] > 0.0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    time_step, duration = checked["time_step"], checked["duration"]
    n_steps = int(round(duration / time_step))
    if n_steps < 1:
        raise ValueError(f"duration {duration} s is shorter than one time_step {time_step} s")
    every = max(1, int(round(output_every / time_step))) if output_every else n_steps
    return pos, rad, pairs, n_steps, every


def _write_data_file(path: Path, positions, radii, bond_pairs, density, velocities, angular_velocities):
    lo = (positions - radii[:, None]).min(axis=0)
    hi = (positions + radii[:, None]).max(axis=0)
    pad = 2.0 * radii.max()
    lines = [
        "LAMMPS data file written by benchmarks/lammps_reference.py (SI units)",
        "",
        f"{len(positions)} atoms",
        f"{len(bond_pairs)} bonds",
        "1 atom types",
        "1 bond types",
        "",
    ]
    for axis, name in enumerate("xyz"):
        lines.append(f"{lo[axis] - pad:.17g} {hi[axis] + pad:.17g} {name}lo {name}hi")
    lines += ["", "Atoms # bpm/sphere", ""]
    # bpm/sphere data columns: atom-ID molecule-ID atom-type diameter density x y z
    lines += [
        f"{i + 1} 1 1 {2.0 * r:.17g} {density:.17g} {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}"
        for i, (p, r) in enumerate(zip(positions, radii, strict=True))
    ]
    # Velocities columns: atom-ID vx vy vz wx wy wz
    lines += ["", "Velocities", ""]
    lines += [
        f"{i + 1} {v[0]:.17g} {v[1]:.17g} {v[2]:.17g} {w[0]:.17g} {w[1]:.17g} {w[2]:.17g}"
        for i, (v, w) in enumerate(zip(velocities, angular_velocities, strict=True))
    ]
    if len(bond_pairs):
        lines += ["", "Bonds", ""]
        lines += [f"{b + 1} 1 {i + 1} {j + 1}" for b, (i, j) in enumerate(bond_pairs)]
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


def _granular_args(e_mod, nu, restitution, x_t, mu_s, mu_roll, k_roll, gamma_roll):
    args = (
        f"hertz/material {e_mod:.17g} {restitution:.17g} {nu:.17g} damping coeff_restitution "
        f"tangential mindlin NULL {x_t:.17g} {mu_s:.17g}"
    )
    if mu_roll > 0.0:
        args += f" rolling sds {k_roll:.17g} {gamma_roll:.17g} {mu_roll:.17g}"
    return args


def _rolling_spring(mass: float, radius: float, r_eff: float, time_step: float) -> tuple[float, float]:
    """SDS rolling stiffness (N/m) and damping (N s/m): k R_eff^2 / I = (0.2/dt)^2, critically damped."""
    inertia = 0.4 * mass * radius**2
    k_roll = inertia * (ROLLING_OMEGA_DT / time_step) ** 2 / r_eff**2
    gamma_roll = 2.0 * math.sqrt(k_roll * inertia) / r_eff
    return k_roll, gamma_roll


def _setup_commands(
    data_path,
    *,
    radii,
    density,
    pot,
    steel,
    pot_pot,
    pot_steel,
    bond,
    gravity,
    plate_z,
    time_step,
    neighbor_skin,
    smooth_breaking,
    with_bonds,
):
    """The LAMMPS input (list of commands) of a bonded-particle scene with a plate, before any output fix."""
    r_max, r_min = float(radii.max()), float(radii.min())
    m_min = density * 4.0 / 3.0 * math.pi * r_min**3
    e_pp, g_pp = effective_moduli(pot, pot)
    e_ps, g_ps = effective_moduli(pot, steel)
    e_wall, nu_wall = wall_equivalent_material(e_ps, g_ps)
    e_pot = youngs_modulus(pot["shear_modulus"], pot["poisson"])
    # pair: R_i / R_eff = 2 for equal spheres (R_eff = R/2); wall: R_eff = R
    k_pp, g_pp_roll = _rolling_spring(m_min, r_min, r_min / 2.0, time_step)
    k_ps, g_ps_roll = _rolling_spring(m_min, r_min, r_min, time_step)
    pair = _granular_args(
        e_pot,
        pot["poisson"],
        pot_pot["restitution"],
        tangential_damping_ratio(e_pp, g_pp),
        pot_pot["static_friction"],
        2.0 * pot_pot["rolling_friction"],
        k_pp,
        g_pp_roll,
    )
    wall = _granular_args(
        e_wall,
        nu_wall,
        pot_steel["restitution"],
        tangential_damping_ratio(e_ps, g_ps),
        pot_steel["static_friction"],
        pot_steel["rolling_friction"],
        k_ps,
        g_ps_roll,
    )
    skin = 0.5 * r_max if neighbor_skin is None else float(neighbor_skin)
    cmds = [
        "units si",
        "dimension 3",
        "boundary m m m",
        "atom_style bpm/sphere",
        "newton on off",
        "comm_modify vel yes",
        f"read_data {data_path}",
        "special_bonds lj/coul 1 1 1",
        "pair_style granular",
        f"pair_coeff * * {pair}",
    ]
    if with_bonds:  # bpm/rotational refuses a system without bonds
        bc = bond_coefficients(bond)
        smooth = "yes" if smooth_breaking else "no"
        cmds += [
            f"bond_style bpm/rotational overlay/pair yes break yes smooth {smooth}",
            # k_r k_s k_twist k_bend F_r,c F_s,c T_twist,c T_bend,c gamma_n gamma_s gamma_roll gamma_twist
            "bond_coeff 1 {k_r:.17g} {k_s:.17g} {k_twist:.17g} {k_bend:.17g} {f_r_crit:.17g} {f_s_crit:.17g} "
            "{t_twist_crit:.17g} {t_bend_crit:.17g} 0 0 0 0".format(**bc),
        ]
    cmds += [
        f"neighbor {skin:.17g} bin",
        "neigh_modify every 1 delay 0 check yes",
        "fix integrate all nve/bpm/sphere",
        f"fix plate all wall/gran granular {wall} zplane {plate_z:.17g} NULL contacts",
    ]
    if gravity:
        cmds.append(f"fix gravity all gravity {gravity:.17g} vector 0 0 -1")
    cmds.append(f"timestep {time_step:.17g}")
    return cmds


def _fix_vector(lmp, fix_id: str) -> np.ndarray:
    lammps = _lammps_module()
    n = lmp.extract_fix(fix_id, lammps.LMP_STYLE_GLOBAL, lammps.LMP_SIZE_VECTOR)
    return np.array(
        [lmp.extract_fix(fix_id, lammps.LMP_STYLE_GLOBAL, lammps.LMP_TYPE_VECTOR, i) for i in range(n)],
        dtype=float,
    )


_LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_SECTION_RE = re.compile(r"^(Pair|Bond|Neigh|Comm|Output|Modify|Other)\s*\|\s*([0-9.eE+-]+)\s*\|", re.M)


def _parse_log(text: str) -> tuple[float, int, int, dict[str, float]]:
    loops = _LOOP_RE.findall(text)
    if not loops:
        raise RuntimeError("LAMMPS log has no 'Loop time' line: the run did not finish")
    loop_time, procs, steps, _atoms = loops[-1]
    tail = text[text.rfind("Loop time of") :]  # the task timing breakdown (min time column) of the last run
    sections = {name.lower(): float(value) for name, value in _SECTION_RE.findall(tail)}
    return float(loop_time), int(procs), int(steps), sections


class _Session:
    """One LAMMPS instance on one MPI rank, logging to a file in a temporary folder that is removed on
    exit."""

    def __init__(self):
        self._dir = tempfile.TemporaryDirectory(prefix="lammps_ref_")
        self.folder = Path(self._dir.name)
        self.log = self.folder / "log.lammps"
        self.lmp = _lammps_module().lammps(cmdargs=["-log", str(self.log), "-screen", "none", "-nocite"])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.lmp.close()
        self._dir.cleanup()

    def commands(self, cmds: Sequence[str]):
        for cmd in cmds:
            self.lmp.command(cmd)

    def log_text(self) -> str:
        self.lmp.flush_buffers()
        return self.log.read_text()


def _check_materials(pot, steel, pot_pot, pot_steel):
    for name, mapping, keys in (
        ("pot", pot, ("shear_modulus", "poisson")),
        ("steel", steel, ("shear_modulus", "poisson")),
        ("pot_pot", pot_pot, ("restitution", "static_friction", "rolling_friction")),
        ("pot_steel", pot_steel, ("restitution", "static_friction", "rolling_friction")),
    ):
        for key in keys:
            if key not in mapping or not math.isfinite(float(mapping[key])):
                raise ValueError(f"{name}.{key} must be given as a finite number")
        if "shear_modulus" in mapping and not mapping["shear_modulus"] > 0.0:
            raise ValueError(f"{name}.shear_modulus must be > 0 Pa, got {mapping['shear_modulus']!r}")
        if "poisson" in mapping and not -1.0 < mapping["poisson"] < 0.5:
            raise ValueError(f"{name}.poisson must be in (-1, 0.5), got {mapping['poisson']!r}")
        if "restitution" in mapping and not 0.0 < mapping["restitution"] <= 1.0:
            raise ValueError(f"{name}.restitution must be in (0, 1], got {mapping['restitution']!r}")
        for key in ("static_friction", "rolling_friction"):
            if key in mapping and mapping[key] < 0.0:
                raise ValueError(f"{name}.{key} must be >= 0, got {mapping[key]!r}")


def _simulate(
    positions,
    radii,
    bond_pairs,
    *,
    particle_density,
    pot,
    steel,
    pot_pot,
    pot_steel,
    bond,
    velocity,
    angular_velocity,
    gravity,
    plate_z,
    time_step,
    duration,
    output_every,
    neighbor_skin,
    smooth_breaking,
    record=None,
    extra_commands=(),
):
    """Shared body of `run_lammps_pot` and the validations; record: {name: LAMMPS equal-style expression}
    whose value is stored every step (returned under 'records', one value per step 0..steps)."""
    pos, rad, pairs, n_steps, every = _check_inputs(
        positions, radii, bond_pairs, particle_density, time_step, duration, output_every
    )
    _check_materials(pot, steel, pot_pot, pot_steel)
    vel = np.broadcast_to(np.asarray(velocity, dtype=float), pos.shape)
    omega = np.broadcast_to(
        np.asarray(0.0 if angular_velocity is None else angular_velocity, float), pos.shape
    )
    if not (np.all(np.isfinite(vel)) and np.all(np.isfinite(omega))):
        raise ValueError("velocity and angular_velocity must be finite, (3,) or (n,3) in m/s and rad/s")
    lammps = _lammps_module()
    started = time.perf_counter()
    with _Session() as s:
        data = s.folder / "scene.data"
        _write_data_file(data, pos, rad, pairs, float(particle_density), vel, omega)
        s.commands(
            _setup_commands(
                data,
                radii=rad,
                density=float(particle_density),
                pot=pot,
                steel=steel,
                pot_pot=pot_pot,
                pot_steel=pot_steel,
                bond=bond,
                gravity=gravity,
                plate_z=plate_z,
                time_step=time_step,
                neighbor_skin=neighbor_skin,
                smooth_breaking=smooth_breaking,
                with_bonds=len(pairs) > 0,
            )
        )
        # f_z of the plate on the particles (column 4 of the contacts array), summed: the plate's normal force
        s.commands(
            ["compute plate_fz all reduce sum f_plate[4]", "fix plate_history all vector 1 c_plate_fz"]
        )
        if len(pairs):
            s.commands(["compute nbond all nbond/atom", "compute bonds_intact all reduce sum c_nbond"])
        s.commands(list(extra_commands))
        for name, expression in (record or {}).items():
            s.commands(
                [f"variable rec_{name} equal {expression}", f"fix rec_{name} all vector 1 v_rec_{name}"]
            )
        s.commands([f"thermo {n_steps}"])
        cpu_started = time.process_time()  # LAMMPS runs in this process, on this thread
        s.commands([f"run {n_steps}"])
        run_cpu_seconds = time.process_time() - cpu_started
        loop_seconds, procs, steps, breakdown = _parse_log(s.log_text())
        force = _fix_vector(s.lmp, "plate_history")
        records = {name: _fix_vector(s.lmp, f"rec_{name}") for name in (record or {})}
        # compute nbond/atom counts each intact bond at both of its particles
        intact = (
            round(
                s.lmp.extract_compute("bonds_intact", lammps.LMP_STYLE_GLOBAL, lammps.LMP_TYPE_SCALAR) / 2.0
            )
            if len(pairs)
            else 0
        )
        order = np.argsort(s.lmp.numpy.extract_atom("id")[: len(pos)])
        final_position = np.array(s.lmp.numpy.extract_atom("x")[: len(pos)])[order]
        final_velocity = np.array(s.lmp.numpy.extract_atom("v")[: len(pos)])[order]
    total = time.perf_counter() - started
    if procs != 1:
        raise RuntimeError(f"LAMMPS ran on {procs} MPI ranks, expected 1")
    if len(force) != steps + 1:
        raise RuntimeError(f"LAMMPS stored the plate force on {len(force)} of {steps + 1} steps")
    step_times = time_step * np.arange(steps + 1)  # fix vector stores steps 0, 1, ..., steps
    peak_index = int(np.argmax(force))
    sample = np.arange(0, steps + 1, every)
    return {
        "particle_count": len(pos),
        "bond_count": len(pairs),
        "steps": steps,
        "time_step": time_step,
        "loop_seconds": loop_seconds,
        "setup_seconds": total - loop_seconds,
        "particle_steps_per_second": len(pos) * steps / loop_seconds,
        "run_cpu_seconds": run_cpu_seconds,
        "particle_steps_per_cpu_second": len(pos) * steps / run_cpu_seconds,
        "peak_plate_force": float(force[peak_index]),
        "peak_time": float(step_times[peak_index]),
        "history_time": step_times[sample],
        "history_plate_force": force[sample],
        "plate_force_every_step": force,
        "bonds_broken": len(pairs) - int(intact),
        "timing_breakdown": breakdown,
        "final_position": final_position,
        "final_velocity": final_velocity,
        "records": records,
    }


def run_lammps_pot(
    positions,
    radii,
    bond_pairs,
    *,
    particle_density: float,
    pot: Mapping[str, float] = DEFAULT_POT,
    steel: Mapping[str, float] = DEFAULT_STEEL,
    pot_pot: Mapping[str, float] = DEFAULT_POT_POT,
    pot_steel: Mapping[str, float] = DEFAULT_POT_STEEL,
    bond: Mapping[str, float] = DEFAULT_BOND,
    velocity=(0.0, 0.0, -2.62),
    gravity: float = 9.81,
    plate_z: float = 0.0,
    time_step: float,
    duration: float = 0.02,
    output_every: float | None = None,
    neighbor_skin: float | None = None,
    smooth_breaking: bool = False,
) -> dict:
    """Run bonded spheres falling on a steel plate in LAMMPS on one MPI rank and return its figures.

    positions (n,3) m, radii (n,) m (or scalar), bond_pairs (m,2) particle indices (0-based), particle_density
    kg/m^3; pot/steel: {'shear_modulus' Pa, 'poisson'}; pot_pot/pot_steel: {'restitution', 'static_friction',
    'rolling_friction'}; bond: EDEM parallel bond {'normal_stiffness', 'shear_stiffness' N/m^3,
    'normal_strength', 'shear_strength' Pa, 'radius' m}; velocity (3,) or (n,3) m/s; gravity m/s^2 along -z;
    the plate is the plane z = plate_z (m) with normal +z; time_step s; duration s; output_every s (None: only
    the last step); neighbor_skin m (None: 0.5 R_max); smooth_breaking: LAMMPS's (1 - B^4) bond softening
    (off: EDEM-like). Bonds form at t = 0 with zero load.

    Returns a dict: particle_count, bond_count, steps, time_step (s), loop_seconds (LAMMPS's "Loop time": the
    run loop alone), setup_seconds (everything else: start-up, data file, set-up, read-back),
    particle_steps_per_second (particles x steps / loop_seconds), run_cpu_seconds (CPU time of the run
    command, its set-up included; below loop_seconds when other processes share the core),
    particle_steps_per_cpu_second, peak_plate_force (N: the largest total normal force on the plate over
    every step), peak_time (s), history_time (k,) s and history_plate_force (k,) N every output_every (the
    force of that step, from t = 0), plate_force_every_step (steps + 1,) N at t = 0, dt, ..., bonds_broken,
    timing_breakdown (seconds per LAMMPS task: pair, bond, neigh, comm, output, modify, other),
    final_position (n,3) m, final_velocity (n,3) m/s.
    """
    result = _simulate(
        positions,
        radii,
        bond_pairs,
        particle_density=particle_density,
        pot=pot,
        steel=steel,
        pot_pot=pot_pot,
        pot_steel=pot_steel,
        bond=bond,
        velocity=velocity,
        angular_velocity=None,
        gravity=gravity,
        plate_z=plate_z,
        time_step=time_step,
        duration=duration,
        output_every=output_every,
        neighbor_skin=neighbor_skin,
        smooth_breaking=smooth_breaking,
    )
    del result["records"]
    return result


# ----------------------------------------------------------------------------------------------------------
# Validation on closed-form cases (run by the __main__ runner; the engine's tests check our own code)
# ----------------------------------------------------------------------------------------------------------

_VALIDATION_RADIUS = 1e-3  # m
_VALIDATION_DENSITY = 1000.0  # kg/m^3
_NO_FRICTION = {"restitution": 1.0, "static_friction": 0.0, "rolling_friction": 0.0}


def validate_single_sphere(
    impact_speed: float = 1.0, restitution: float = 1.0, steps_per_contact: int = 2000
) -> dict:
    """A sphere (R = 1 mm, 1000 kg/m^3) hits the plate at impact_speed (m/s) without gravity.

    With restitution 1 the contact is elastic Hertz: delta_max = (15 m v^2 / (16 E* sqrt(R)))^(2/5), F_max =
    4/3 E* sqrt(R) delta_max^1.5, t_c = 2.9432 delta_max / v (E* pot-steel). Returns LAMMPS's peak force,
    contact time (steps with a non-zero plate force times dt) and rebound speed next to the closed-form
    values.
    """
    r, rho, v = _VALIDATION_RADIUS, _VALIDATION_DENSITY, float(impact_speed)
    mass = rho * 4.0 / 3.0 * math.pi * r**3
    e_star, _ = effective_moduli(DEFAULT_POT, DEFAULT_STEEL)
    delta_max = (15.0 * mass * v**2 / (16.0 * e_star * math.sqrt(r))) ** 0.4
    contact_time = HERTZ_CONTACT_TIME_FACTOR * delta_max / v
    dt = contact_time / steps_per_contact
    gap = 0.01 * r
    res = _simulate(
        np.array([[0.0, 0.0, r + gap]]),
        r,
        np.zeros((0, 2)),
        particle_density=rho,
        pot=DEFAULT_POT,
        steel=DEFAULT_STEEL,
        pot_pot=_NO_FRICTION,
        pot_steel={**_NO_FRICTION, "restitution": restitution},
        bond=DEFAULT_BOND,
        velocity=(0.0, 0.0, -v),
        angular_velocity=None,
        gravity=0.0,
        plate_z=0.0,
        time_step=dt,
        duration=gap / v + 1.5 * contact_time,
        output_every=None,
        neighbor_skin=None,
        smooth_breaking=False,
    )
    return {
        "peak_force": res["peak_plate_force"],
        "peak_force_hertz": 4.0 / 3.0 * e_star * math.sqrt(r) * delta_max**1.5,
        "contact_time": float(np.count_nonzero(res["plate_force_every_step"] != 0.0)) * dt,
        "contact_time_hertz": contact_time,
        "rebound_speed": float(res["final_velocity"][0, 2]),
        "restitution": restitution,
        "time_step": dt,
    }


def _two_spheres(separation_ratio: float = 2.2):
    r = _VALIDATION_RADIUS
    positions = np.array([[0.0, 0.0, 0.0], [separation_ratio * r, 0.0, 0.0]])
    return positions, r, np.array([[0, 1]])


def validate_bonded_pair_axial(
    speed: float = 1e-3, periods: float = 2.0, steps_per_period: int = 2000
) -> dict:
    """Two spheres (R = 1 mm) bonded across a 0.2 R gap (so no contact) move apart at +-speed (m/s).

    The separation oscillates with period 2 pi sqrt(m*/k_r), m* = m/2, k_r = k_n pi R_B^2. Returns the period
    measured from successive upward zero crossings of r - r0 (linear interpolation) and the closed form.
    """
    positions, r, pairs = _two_spheres()
    mass = _VALIDATION_DENSITY * 4.0 / 3.0 * math.pi * r**3
    k_r = bond_coefficients(DEFAULT_BOND)["k_r"]
    period = 2.0 * math.pi * math.sqrt(0.5 * mass / k_r)
    dt = period / steps_per_period
    res = _simulate(
        positions,
        r,
        pairs,
        particle_density=_VALIDATION_DENSITY,
        pot=DEFAULT_POT,
        steel=DEFAULT_STEEL,
        pot_pot=_NO_FRICTION,
        pot_steel=_NO_FRICTION,
        bond=DEFAULT_BOND,
        velocity=np.array([[-speed, 0.0, 0.0], [speed, 0.0, 0.0]]),
        angular_velocity=None,
        gravity=0.0,
        plate_z=-1.0,
        time_step=dt,
        duration=periods * period,
        output_every=None,
        neighbor_skin=None,
        smooth_breaking=False,
        record={"sep": "sqrt((x[2]-x[1])^2+(y[2]-y[1])^2+(z[2]-z[1])^2)"},
    )
    stretch = res["records"]["sep"] - (positions[1, 0] - positions[0, 0])
    down = np.nonzero((stretch[:-1] > 0.0) & (stretch[1:] <= 0.0))[
        0
    ]  # after half a period, then every period
    crossings = (down + stretch[down] / (stretch[down] - stretch[down + 1])) * dt
    return {
        "period": float(np.mean(np.diff(crossings))) if len(crossings) > 1 else float("nan"),
        "period_closed_form": period,
        "amplitude": float(np.max(np.abs(stretch))),
        "amplitude_closed_form": 2.0 * speed / (2.0 * math.pi / period),
        "time_step": dt,
    }


def validate_bond_break_order(
    mode: str, strength: float = 100.0, spin: float = 300.0, steps_per_period: int = 4000
) -> dict:
    """Spin two bonded spheres about the bond axis (mode 'twist') or about z (mode 'bend') in opposite senses.

    With weak bonds (strength Pa for both sigma_c and tau_c) the bond breaks when the twisting moment k_tw psi
    reaches T_t,c = tau_c J / R_B, or the bending moment k_b theta reaches T_b,c = sigma_c I / R_B. Returns
    the moments of the steps before and at the break (from the relative rotation integrated from the recorded
    spins) and both critical moments: it tells which ``bond_coeff`` slot this LAMMPS build reads as the
    twisting and which as the bending limit.
    """
    if mode not in ("twist", "bend"):
        raise ValueError(f"mode must be 'twist' or 'bend', got {mode!r}")
    positions, r, pairs = _two_spheres()
    bond = {**DEFAULT_BOND, "normal_strength": strength, "shear_strength": strength}
    bc = bond_coefficients(bond)
    mass = _VALIDATION_DENSITY * 4.0 / 3.0 * math.pi * r**3
    inertia = 0.4 * mass * r**2
    stiffness = bc["k_twist"] if mode == "twist" else bc["k_bend"]
    period = 2.0 * math.pi / math.sqrt(2.0 * stiffness / inertia)
    dt = period / steps_per_period
    axis = np.array([1.0, 0.0, 0.0]) if mode == "twist" else np.array([0.0, 0.0, 1.0])
    column = "omegax" if mode == "twist" else "omegaz"
    res = _simulate(
        positions,
        r,
        pairs,
        particle_density=_VALIDATION_DENSITY,
        pot=DEFAULT_POT,
        steel=DEFAULT_STEEL,
        pot_pot=_NO_FRICTION,
        pot_steel=_NO_FRICTION,
        bond=bond,
        velocity=0.0,
        angular_velocity=np.array([spin * axis, -spin * axis]),
        gravity=0.0,
        plate_z=-1.0,
        time_step=dt,
        duration=0.5 * period,
        output_every=None,
        neighbor_skin=None,
        smooth_breaking=False,
        record={"w1": "c_w1", "w2": "c_w2", "intact": "c_bonds_intact"},
        extra_commands=[
            "group first id 1",
            "group second id 2",
            f"compute spin all property/atom {column}",
            "compute w1 first reduce sum c_spin",
            "compute w2 second reduce sum c_spin",
        ],
    )
    w_rel = res["records"]["w1"] - res["records"]["w2"]
    intact = res["records"]["intact"]
    broken = np.nonzero(intact < 1.0)[0]
    if len(broken) == 0:
        raise RuntimeError(f"the {mode} test bond did not break: raise spin")
    # relative rotation at every step (trapezoid rule on the recorded spins); the bond broke during step
    # broken[0], so the critical moment lies between the moments of steps broken[0] - 1 and broken[0]
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (w_rel[1:] + w_rel[:-1]) * dt)])
    return {
        "mode": mode,
        "moment_before_break": stiffness * abs(float(angle[broken[0] - 1])),
        "moment_at_break": stiffness * abs(float(angle[broken[0]])),
        "t_twist_crit": bc["t_twist_crit"],
        "t_bend_crit": bc["t_bend_crit"],
        "time_step": dt,
    }


# ----------------------------------------------------------------------------------------------------------
# The pot benchmark and the runner
# ----------------------------------------------------------------------------------------------------------


def pot_drop_inputs(particle_radius: float = 1e-3, gap: float = 1e-4, rayleigh_fraction: float = 0.1) -> dict:
    """The benchmark pot of issue 2 item 6 as keyword arguments for `run_lammps_pot`.

    Simple-cubic pot at particle_radius (m) with its lowest sphere gap (m) above the plate z = 0, particle
    density scaled to the pot's 19.75 g, time step rayleigh_fraction x the Rayleigh step. Returns positions
    (n,3) m, radii (n,) m, bond_pairs (m,2), particle_density kg/m^3, time_step s.
    """
    positions, radii, bond_pairs = pot_lattice(particle_radius)
    positions = positions.copy()
    positions[:, 2] += gap - float(np.min(positions[:, 2] - radii))
    density = pot_particle_density(radii)
    dt = rayleigh_fraction * rayleigh_time_step(
        float(radii.min()), density, DEFAULT_POT["shear_modulus"], DEFAULT_POT["poisson"]
    )
    return {
        "positions": positions,
        "radii": radii,
        "bond_pairs": bond_pairs,
        "particle_density": density,
        "time_step": dt,
    }


def benchmark_pot(
    particle_radius: float = 1e-3,
    repeats: int = 3,
    duration: float = 0.02,
    neighbor_skin: float | None = None,
) -> dict:
    """Run the benchmark pot `repeats` times; particle_steps_per_second is the best run (least disturbed by
    other load on the machine), with every run's figures in 'all_particle_steps_per_second',
    'all_particle_steps_per_cpu_second' and 'all_peak_plate_force' (N; identical runs must agree)."""
    inputs = pot_drop_inputs(particle_radius)
    runs = [
        run_lammps_pot(**inputs, duration=duration, output_every=5e-4, neighbor_skin=neighbor_skin)
        for _ in range(repeats)
    ]
    best = max(runs, key=lambda res: res["particle_steps_per_second"])
    return {
        **best,
        "all_particle_steps_per_second": [res["particle_steps_per_second"] for res in runs],
        "all_particle_steps_per_cpu_second": [res["particle_steps_per_cpu_second"] for res in runs],
        "all_peak_plate_force": [res["peak_plate_force"] for res in runs],
    }


def _print_validation() -> None:
    elastic = validate_single_sphere()
    damped = validate_single_sphere(restitution=DEFAULT_POT_STEEL["restitution"])
    axial = validate_bonded_pair_axial()
    print("Validation (LAMMPS vs closed form)")
    print(
        f"  sphere on plate, elastic Hertz: peak force {elastic['peak_force']:.6g} N vs "
        f"{elastic['peak_force_hertz']:.6g} N ({_pct(elastic['peak_force'], elastic['peak_force_hertz'])}), "
        f"contact time {elastic['contact_time'] * 1e6:.2f} us vs "
        f"{elastic['contact_time_hertz'] * 1e6:.2f} us "
        f"({_pct(elastic['contact_time'], elastic['contact_time_hertz'])})"
    )
    print(
        f"  sphere on plate, e = {damped['restitution']}: rebound/impact speed {damped['rebound_speed']:.5f}"
    )
    print(
        f"  bonded pair, axial: period {axial['period'] * 1e3:.5f} ms vs 2 pi sqrt(m*/k_r) = "
        f"{axial['period_closed_form'] * 1e3:.5f} ms ({_pct(axial['period'], axial['period_closed_form'])})"
    )
    for mode in ("twist", "bend"):
        res = validate_bond_break_order(mode)
        crit = res["t_twist_crit"] if mode == "twist" else res["t_bend_crit"]
        print(
            f"  bonded pair, {mode} to failure: breaks between {res['moment_before_break']:.5g} and "
            f"{res['moment_at_break']:.5g} N m (one step); T_{mode},c = {crit:.5g} N m"
        )


def _pct(value: float, reference: float) -> str:
    return f"{100.0 * (value - reference) / reference:+.3f} %"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radius-mm", type=float, nargs="+", default=[1.0], help="particle radii (mm)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per radius (the best is reported)")
    parser.add_argument("--duration", type=float, default=0.02, help="simulated time (s)")
    parser.add_argument("--skin-ratio", type=float, default=0.5, help="neighbour skin / particle radius")
    parser.add_argument("--no-validation", action="store_true", help="skip the closed-form checks")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.duration <= 0 or args.skin_ratio <= 0 or min(args.radius_mm) <= 0:
        parser.error("--repeats must be >= 1 and --duration, --skin-ratio, --radius-mm > 0")
    try:
        lammps = _lammps_module()
    except LammpsUnavailable as exc:
        print(f"LAMMPS reference skipped: {exc}")
        return 1
    print(
        f"LAMMPS {lammps.__version__} (pip lammps[mpi]), 1 MPI rank, 1 OpenMP thread; load average "
        f"{os.getloadavg()[0]:.2f}"
    )
    if not args.no_validation:
        _print_validation()
    for radius_mm in args.radius_mm:
        r = radius_mm * 1e-3
        res = benchmark_pot(
            r, repeats=args.repeats, duration=args.duration, neighbor_skin=args.skin_ratio * r
        )
        shares = ", ".join(
            f"{k} {100.0 * v / res['loop_seconds']:.0f} %"
            for k, v in res["timing_breakdown"].items()
            if v > 0.01 * res["loop_seconds"]
        )
        print(
            f"Pot drop, R = {radius_mm:g} mm: {res['particle_count']} particles, {res['bond_count']} bonds, "
            f"{res['steps']} steps of {res['time_step'] * 1e6:.4f} us"
        )
        print(
            f"  particle-steps/s {res['particle_steps_per_second']:.4g} (best of "
            f"{', '.join(f'{v:.4g}' for v in res['all_particle_steps_per_second'])}); loop "
            f"{res['loop_seconds']:.2f} s ({shares})"
        )
        print(
            f"  per CPU second of the run: {res['particle_steps_per_cpu_second']:.4g} particle-steps "
            f"(CPU {res['run_cpu_seconds']:.2f} s; wall/CPU "
            f"{res['loop_seconds'] / res['run_cpu_seconds']:.2f}: "
            "above 1 means other processes took the core)"
        )
        print(
            f"  peak plate force {res['peak_plate_force']:.4f} N at {res['peak_time'] * 1e3:.3f} ms; "
            f"bonds broken {res['bonds_broken']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
