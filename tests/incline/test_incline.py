"""The inclined-plane study: closed-form onset of a bonded block, the tipping geometry, convergence of
the pot's onset in rate and criterion, and the refusals."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from materials import Library
from workbench.bulk_tests import incline as inc
from workbench.cli.main import main
from workbench.drop.scene import PotParticles

G = 9.81
#: the coarse pot at a fixed (immutable) card version, so the dynamics these tests read cannot move
COARSE = dict(particle_radius_mm=2.5, card="sunflower-pot-50@2.0.0")


def _block(nx=4, ny=4, nz=2, radius=2e-3, density=600.0, gap=5e-5):
    """A simple-cubic block of touching spheres, bonded to their lattice neighbours, resting ``gap`` above
    z = 0 (16 x 16 x 8 mm at the defaults: wider than tall)."""
    idx = np.array([(i, j, k) for i in range(nx) for j in range(ny) for k in range(nz)])
    pos = idx * 2.0 * radius
    pos = pos - pos.mean(axis=0)
    pos[:, 2] += gap + radius - pos[:, 2].min()
    pairs = [
        (a, b)
        for a in range(len(idx))
        for b in range(a + 1, len(idx))
        if np.abs(idx[a] - idx[b]).sum() == 1
    ]
    n = len(pos)
    mass = density * 4 / 3 * math.pi * radius**3 * n
    return PotParticles(
        position=pos, velocity=np.zeros_like(pos), radius=np.full(n, radius),
        bond_pairs=np.array(pairs, dtype=np.int64), body_position=pos - pos.mean(axis=0),
        particle_density=density, pot_mass=mass, shape_volume=float(n * (2 * radius) ** 3),
        solid_fraction=math.pi / 6, lattice_turn_deg=0.0, seed=0, time_to_contact=0.0,
        time_since_release=0.0, impact_speed=0.0,
    )


def test_bonded_block_slides_at_its_contact_friction():
    # A rigid block on a plane slides when tan(phi) = mu_s of its contacts (Coulomb, all contacts slip
    # together). The block: 32 spheres with bonds 1000 x the pot's (rigid at this load), mu_s = 0.5 to
    # steel. The study's detection lags the onset by criterion_lag (a rigid block's kinematics after the
    # onset, local damping included), so detection - lag is the onset; what is left is the angle step of
    # one output (rate x 1 ms = 0.01 deg) and the block's elastic response: 0.1 deg allowed, i.e.
    # 0.1 deg x (1 + mu^2) = 0.0022 in tan. The detection itself lies above the onset by about the lag.
    pot = Library().resolve("sunflower-pot-50@2.0.0")
    card = pot.derive(
        {
            "interactions.q235-steel.static_friction": 0.5,
            "bond.normal_stiffness": pot.get("bond.normal_stiffness") * 1000,
            "bond.shear_stiffness": pot.get("bond.shear_stiffness") * 1000,
            "bond.normal_strength": 1e9,
            "bond.shear_strength": 1e9,
        },
        version="99.0.0",
        note="rigid block test",
    )
    ri = inc.resolve_incline(
        inc.InclineConfig(card=card, orientation="wide_face_down", particle_radius_mm=2.5)
    )
    block = _block()
    arrays, facts = inc.run_tilt(ri, block)
    s = inc.summarize(ri, block, arrays, facts, 0.0)
    onset = math.atan(0.5)
    assert s["friction_coefficient"] == pytest.approx(0.5, abs=math.radians(0.1) * 1.25)
    lag = math.radians(s["criterion_lag_deg"])
    assert onset + 0.5 * lag <= math.radians(s["detection_angle_deg"]) <= onset + 1.5 * lag
    assert s["rotation_at_detection_deg"] < 1.0  # it slid, it did not tip


@pytest.mark.parametrize("orientation", ["narrow_face_down", "wide_face_down", "side"])
def test_tipping_tangents(orientation):
    # narrow face down: half the 22 mm face over the mass centre's height above it; the frustum's
    # centroid z_c = h (A1 + 2 sqrt(A1 A2) + 3 A2) / (4 (A1 + sqrt(A1 A2) + A2)) = 31.17 mm
    a1, a2, h = 22.0**2, 50.0**2, 50.0
    zc = h * (a1 + 2 * math.sqrt(a1 * a2) + 3 * a2) / (4 * (a1 + math.sqrt(a1 * a2) + a2))
    # on its side: the distance from the mass centre (0, 0, zc) to the face y = 11 + 0.28 z, and the
    # foot's distance along the face from the narrow edge (the down-slope edge)
    slope = 14.0 / 50.0
    norm = math.hypot(1.0, slope)
    height = (11.0 + slope * zc) / norm
    along = (-11.0 * slope + zc) / norm
    expected = {"narrow_face_down": 11.0 / zc, "wide_face_down": 25.0 / (h - zc), "side": along / height}
    got = inc.tipping_tangent(orientation, (0.05, 0.022, 0.05))
    assert got == pytest.approx(expected[orientation], rel=1e-9)
    assert expected["narrow_face_down"] == pytest.approx(0.353, abs=1e-3)  # 19.4 deg: tips first


def _corrected_onsets(rate, slide_speeds, start=35.0):
    cfg = inc.InclineConfig(
        rate_deg_s=rate, slide_speed_mm_s=max(slide_speeds), start_angle_deg=start, **COARSE
    )
    ri = inc.resolve_incline(cfg)
    arrays, _ = inc.run_tilt(ri, inc.place_resting(ri, 0))
    out = {}
    for v in slide_speeds:
        k, tip = inc.onset(arrays, ri.settle, v * 1e-3, ri.tip_angle)
        assert k is not None and tip is None
        detected = arrays["angle"][k]
        lag = inc.criterion_lag(ri.rate, v * 1e-3, detected, G, ri.drop.config.local_damping)
        out[v] = (math.tan(detected), math.tan(detected - lag))
    return out


def test_rate_and_criterion_do_not_change_the_onset():
    # Two rates (5 and 10 deg/s) x two thresholds (10 and 20 mm/s) on the coarse pot on its side. The
    # detection angle moves with both (the rigid-block lag sqrt(2 v omega cos phi / ((1 - alpha) g))
    # ranges over 0.81-1.62 deg here); the onset (detection - lag) must not: within 0.015 in tan, an eighth
    # of the width of the paper's measured range (0.73-0.85), the resolution its data allow. Measured:
    # detection 0.805-0.828, onset 0.776-0.786.
    runs = {rate: _corrected_onsets(rate, (10.0, 20.0)) for rate in (5.0, 10.0)}
    detected = [d for r in runs.values() for d, _ in r.values()]
    onsets = [o for r in runs.values() for _, o in r.values()]
    assert max(detected) - min(detected) > 0.015  # the criterion and the rate do matter before the lag
    assert max(onsets) - min(onsets) <= 0.015
    assert all(o < d for d, o in zip(detected, onsets, strict=True))


def test_tipping_is_detected_at_run_time():
    # narrow face down tips at tan = 0.353 (19.4 deg); the refusal before the run is bypassed here to see
    # the run-time detection (rotation beyond tip_angle_deg before sliding) name the orientation
    ri = inc.resolve_incline(
        inc.InclineConfig(start_angle_deg=0.0, rate_deg_s=20.0, max_angle_deg=30.0, **COARSE)
    )
    cfg = ri.config.model_copy(update={"orientation": "narrow_face_down"})
    ri = inc.ResolvedIncline(**{**ri.__dict__, "config": cfg})
    with pytest.raises(inc.InclineRunError) as err:
        inc.run_tilt(ri, inc.place_resting(ri, 0))
    assert err.value.field == "orientation"


def _cli(*args):
    return CliRunner().invoke(main, ["incline", *args])


@pytest.mark.parametrize(
    "args, option",
    [
        (["--max-angle-deg", "95"], "--max-angle-deg"),
        (["--orientation", "narrow_face_down"], "--orientation"),
        (["--surface", "no-such-card"], "--surface"),
        (["--card", "no-such-pot"], "--card"),
        (["--start-angle-deg", "40", "--max-angle-deg", "30"], "--max-angle-deg"),
        (["--rate-deg-s", "0"], "--rate-deg-s"),
    ],
)
def test_cli_refuses_bad_input(args, option):
    r = _cli(*args)
    assert r.exit_code == 2, r.output
    assert option in r.output


def test_cli_never_slides_names_max_angle():
    r = _cli("--card", COARSE["card"], "--particle-radius-mm", "2.5", "--start-angle-deg", "30",
             "--max-angle-deg", "32")
    assert r.exit_code == 1, r.output
    assert "--max-angle-deg" in r.output
