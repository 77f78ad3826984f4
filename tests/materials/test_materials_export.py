"""The LAMMPS snippet's coefficients against independent computations from the card."""

import math
import re

import numpy as np
import pytest

from geometry import bond_candidates
from materials import Library
from materials.export import lammps, rows

POT = "sunflower-pot-50"


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    return Library(tmp_path_factory.mktemp("lib"))


@pytest.fixture(scope="module", params=["1.0.0", "2.0.0"])
def cards(request, library):
    """(pot, steel) for the touching 1.0.0 and the gapped 2.0.0 pot: both hold the paper's values."""
    return library.resolve(f"{POT}@{request.param}"), library.resolve("q235-steel")


def numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[+-]?\d+)?(?![\w.])", line)]


def test_bond_coeff_line(cards):
    pot, steel = cards
    text = lammps(pot, {"q235-steel": steel})
    (line,) = [x for x in text.splitlines() if x.startswith("bond_coeff")]
    got = numbers(line)[1:]  # drop the bond type
    rb, kn, sc = 1.542e-3, 0.85e6, 2.25e4
    area, polar = math.pi * rb**2, math.pi * rb**4 / 2
    expected = [
        kn * area,
        kn * area,
        kn * polar,
        kn * polar / 2,
        sc * area,
        sc * area,
        sc * polar / rb,  # twisting limit tau_c J / R_B (tau_c = sigma_c here), read before bending
        sc * polar / 2 / rb,  # bending limit sigma_c I / R_B
        0,
        0,
        0,
        0,
    ]
    # printed to 6 significant digits
    assert got == pytest.approx(expected, rel=1e-5, abs=1e-30)


def lammps_wall_moduli(e_ij, nu):
    """LAMMPS's wall mixing (GranSubMod::mix_stiffnessE_wall / mix_stiffnessG_wall)."""
    return e_ij / (2 * (1 - nu**2)), e_ij / (4 * (2 - nu) * (1 + nu))


def test_mixed_moduli_reproduce_edem_effective_moduli(cards):
    pot, steel = cards
    text = lammps(pot, {"q235-steel": steel})
    (wall,) = [x for x in text.splitlines() if x.startswith("fix wall_q235_steel")]
    m = re.search(r"hertz/material (\S+) (\S+) (\S+) tangential mindlin NULL (\S+) (\S+)", wall)
    e_ij, e, nu, x_t, mu = (float(g) for g in m.groups())
    assert (e, mu) == (0.225, 0.79)
    e_pot, e_steel = 2 * 1.35e6 * 1.38, 2 * 8.2e10 * 1.28
    e_star = 1 / ((1 - 0.38**2) / e_pot + (1 - 0.28**2) / e_steel)
    g_star = 1 / ((2 - 0.38) / 1.35e6 + (2 - 0.28) / 8.2e10)
    e_eff, g_eff = lammps_wall_moduli(e_ij, nu)
    assert x_t == pytest.approx(math.sqrt(4 * g_star / e_star), rel=1e-5)  # EDEM's tangential damping
    assert e_eff == pytest.approx(e_star, rel=1e-5) and g_eff == pytest.approx(g_star, rel=1e-5)
    (self_pair,) = [x for x in text.splitlines() if x.startswith("pair_coeff 1 1")]
    assert numbers(self_pair)[2:5] == pytest.approx([e_pot, 0.325, 0.38], rel=1e-6)
    assert " rolling sds " in self_pair and self_pair.split("rolling sds ")[1].split()[2] == "0.8"  # 2 x 0.40


def test_rows_cover_every_stored_parameter(cards):
    pot, _ = cards
    got = {r.path: (r.value, r.unit) for r in rows(pot)}
    assert got["bond.radius"] == (1.542e-3, "m")
    assert got["shear_modulus"] == (1.35e6, "Pa")
    assert got["particle_model.particle_radius"] == (1.0e-3, "m")
    assert got["particle_model.contact_radius"] == ({"1.0.0": 1.05e-3, "2.0.0": 1.1e-3}[pot.version], "m")
    # aliases and the contact ratio are computed from stored fields, not listed as rows of their own
    assert "bond.stiffness" not in got and "particle_model.contact_ratio" not in got and len(got) == 16


def test_snippet_says_how_the_assembly_is_packed(cards):
    pot, steel = cards
    text = lammps(pot, {"q235-steel": steel})
    pm = pot.particle_model
    (placing,) = [x for x in text.splitlines() if x.startswith(f"# assembly '{pm.assembly}'")]
    if pm.assembly == "gapped":
        assert "CONTACT radius 0.0011 m" in placing
        assert "2 x 0.0011 = 0.0022 m apart" in text and "physical spheres are 0.0002 m apart" in text
    else:
        assert "nearest neighbours 0.002 m apart" in placing
    assert "('set type 1 diameter')" in text and "diameter 2 x 0.001 = 0.002 m" in text  # physical radius
    assert "r the physical radius 0.001 m" in text  # the bulk-mass density uses the physical spheres


def _lammps_or_skip():
    """The pip `lammps[mpi]` wheel needs libmpi.so.12 from <venv>/lib, loaded by absolute path."""
    import ctypes
    import sys
    from pathlib import Path

    lib = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if lib.exists():
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
    lammps = pytest.importorskip("lammps")
    try:
        lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except OSError as exc:
        pytest.skip(f"LAMMPS library cannot be loaded: {exc}")
    if not {"GRANULAR", "BPM"} <= set(lmp.installed_packages):
        lmp.close()
        pytest.skip("this LAMMPS build lacks GRANULAR or BPM")
    return lmp


def _run_snippet(pot, steel, positions: np.ndarray) -> tuple[int, int, list[str]]:
    """Run the snippet in LAMMPS on spheres at `positions` (n, 3), m, a few steps:
    (atom count, bond count, the commented bonding recipe)."""
    from materials.export import BOX_MARKER

    head, tail = lammps(pot, {"q235-steel": steel}).split(BOX_MARKER + "\n")
    lmp = _lammps_or_skip()
    try:
        lmp.commands_string(head)
        lmp.commands_string(
            "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01\n"
            "create_box 1 box bond/types 1 extra/bond/per/atom 6 extra/special/per/atom 6\n"
        )
        lmp.commands_list([f"create_atoms 1 single {x!r} {y!r} {z!r}" for x, y, z in positions.tolist()])
        lmp.commands_string(
            f"set type 1 diameter {2 * pot.particle_model.particle_radius!r}\nset type 1 density 500.0\n"
        )
        contact, bonds = tail.split("\nspecial_bonds lj/coul 1 1 1\n")
        lmp.commands_string(contact)
        bonding = [x[6:] for x in contact.splitlines() if x.startswith("#     ")]  # the commented recipe
        lmp.commands_list(bonding)
        lmp.commands_string("special_bonds lj/coul 1 1 1\n" + bonds)
        lmp.commands_string("timestep 1e-7\nrun 20\n")
        return lmp.get_natoms(), lmp.extract_global("nbonds"), bonding
    finally:
        lmp.close()


def test_snippet_runs_in_lammps(library):
    """The snippet is accepted by LAMMPS: two touching bonded spheres above the plate, a few steps."""
    pot, steel = library.resolve(f"{POT}@1.0.0"), library.resolve("q235-steel")
    assert pot.particle_model.assembly == "touching"
    natoms, nbonds, bonding = _run_snippet(pot, steel, np.array([[0.0, 0.0, 0.003], [0.002, 0.0, 0.003]]))
    assert bonding[1] == "create_bonds many all all 1 0.0 0.0021000021"  # 2 x 1.05 mm, + 1e-6 round-off
    assert (natoms, nbonds) == (2, 1)


def test_gapped_lattice_bonds_every_neighbour_in_lammps(library):
    """A 4 x 4 x 4 simple-cubic lattice at the contact radius (neighbours exactly 2 Rc apart): LAMMPS
    bonds every lattice neighbour, as geometry.bond_candidates does (the cutoff's margin covers round-off)."""
    pot, steel = library.resolve(f"{POT}@2.0.0"), library.resolve("q235-steel")
    pm = pot.particle_model
    assert pm.assembly == "gapped"
    n, spacing = 4, 2 * pm.contact_radius
    grid = np.arange(n) * spacing
    positions = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    positions += np.array([-0.00337, -0.00291, 0.00213])  # off round numbers, above the plate at z = 0
    expected = len(bond_candidates(positions, np.full(len(positions), pm.contact_radius)))
    assert expected == 3 * n * n * (n - 1)  # nearest neighbours only, no diagonals
    natoms, nbonds, bonding = _run_snippet(pot, steel, positions)
    assert bonding[1] == "create_bonds many all all 1 0.0 0.0022000022"
    assert (natoms, nbonds) == (n**3, expected)
