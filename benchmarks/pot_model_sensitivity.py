"""How the drop's peak force depends on the pot's particle model (docs/pot-model.md).

    python benchmarks/pot_model_sensitivity.py [--quick] [--workers 2] [--out sensitivity.csv]

Factors: contact/particle radius ratio rc/r, packing, physical particle radius r and the bond radius
Rb (the paper's range 1.32-2.20 mm, optimum 1.542 mm). rc/r = 1.0 stands for today's ``touching``
assembly (spheres packed at r, bonds to lattice neighbours via contact radius 1.05 r); rc/r > 1 is the
``gapped`` assembly (spheres packed at rc, physical radius r, bonds bridge the 2 (rc - r) gaps).

The full cross product (5 x 2 x 4 x 3 = 120 drops) is too much for a 2-core machine, so the default
grid is three subsets (``grid_points``):

- ``ratio``: every rc/r x packing x bond radius at r = 1 mm (30 drops);
- ``radius``: r in --radii (default 0.75, 1.0, 1.5, 2.0 mm) at rc/r = --default-ratio, both packings,
  Rb = 1.542 mm (the r = 1 mm points are shared with ``ratio``). r = 0.75 mm stays in: simple cubic
  gapped there is 13,630 particles and took 41 s per drop on the 2-core machine (r = 1 mm: 24 s);
- ``seeds``: packing seeds 1 and 2 at the candidate default (--default-ratio, --default-packing,
  r = 1 mm) for Rb = 1.542 mm and 1.32 mm (the end of the bond-radius range nearest the target there),
  to show the seed spread next to the factor effects and whether the range still brackets the target
  once seeds are averaged (4 drops; 40 in all).

--quick runs two points only (rc/r = 1.1, r = 1 mm, Rb = 1.542 mm, both packings).

Every point is one drop (``workbench.drop.study.run_replicate``, the card's other parameters: pot-steel
static friction 0.790, pot-pot restitution 0.325). Results are checkpointed per point (a JSON-lines
file next to --out; delete it to recompute) so a killed run resumes, then written atomically to --out
(.csv: one flat row per point; .json: the rows with each drop's notes and plate-force trace, and the
run's metadata) and printed as markdown tables. Each row holds every key of the summary's
``peak_force_N`` and every ``*_phases_N`` dict, so new measurement models show up without changes
here; ``pulse_figures`` adds the force over the first millisecond of touch and after it, and a load
duration that loose or bouncing bottom particles do not distort. Wall times are per drop, with
``workers`` drops at a time on the machine: compare them within one run only.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

#: the grid's levels (mm, dimensionless)
RATIOS = (1.0, 1.05, 1.1, 1.2, 1.3)
PACKINGS = ("simple_cubic", "random")
RADII_MM = (0.75, 1.0, 1.5, 2.0)
BOND_RADII_MM = (1.32, 1.542, 2.20)
PAPER_BOND_RADIUS_MM = 1.542
#: touching assembly: bonds to lattice neighbours via this contact radius / particle radius
TOUCHING_CONTACT_RATIO = 1.05
TARGET_N = 11.78

POINT_KEYS = ("rc_ratio", "packing", "particle_radius_mm", "bond_radius_mm", "seed")


def make_point(rc_ratio: float, packing: str, radius_mm: float, bond_radius_mm: float, seed: int = 0) -> dict:
    """One drop of the grid as a JSON-able dict (its canonical JSON is the checkpoint key)."""
    return {
        "rc_ratio": float(rc_ratio),
        "packing": packing,
        "particle_radius_mm": float(radius_mm),
        "bond_radius_mm": float(bond_radius_mm),
        "seed": int(seed),
    }


def grid_points(
    radii_mm=RADII_MM, default_ratio: float = 1.1, default_packing: str = "simple_cubic"
) -> dict[str, list[dict]]:
    """The default subsets of the cross product, by name (see the module docstring)."""
    ratio = [make_point(q, pk, 1.0, rb) for q in RATIOS for pk in PACKINGS for rb in BOND_RADII_MM]
    radius = [make_point(default_ratio, pk, r, PAPER_BOND_RADIUS_MM) for r in radii_mm for pk in PACKINGS]
    seeds = [
        make_point(default_ratio, default_packing, 1.0, rb, s)
        for rb in (PAPER_BOND_RADIUS_MM, BOND_RADII_MM[0])
        for s in (1, 2)
    ]
    return {"ratio": ratio, "radius": radius, "seeds": seeds}


def quick_points() -> dict[str, list[dict]]:
    return {"quick": [make_point(1.1, pk, 1.0, PAPER_BOND_RADIUS_MM) for pk in PACKINGS]}


def drop_config(point: dict, device: str = "cpu"):
    """The DropConfig of a point: the pot card with the point's bond radius, the point's assembly."""
    from materials import Library
    from materials.versions import bump
    from workbench.drop.config import DEFAULT_POT_CARD, DropConfig

    card = Library().resolve(DEFAULT_POT_CARD)
    rb = point["bond_radius_mm"] * 1e-3
    if card.bond is None:
        raise ValueError(f"{card.ref} has no bond parameters to vary")
    if abs(card.bond.radius.value - rb) > 1e-12:
        card = card.derive(
            {"bond.radius": rb},
            version=bump(card.version, "patch"),
            note=f"sensitivity study: bond radius {rb * 1e3:g} mm",
        )
    r = point["particle_radius_mm"]
    q = point["rc_ratio"]
    touching = q == 1.0
    return DropConfig(
        card=card,
        assembly="touching" if touching else "gapped",
        particle_radius_mm=r,
        contact_radius_mm=(TOUCHING_CONTACT_RATIO if touching else q) * r,
        packing=point["packing"],
        seed=point["seed"],
        device=device,
    )


def bond_connectivity(count: int, pairs) -> tuple[int, int]:
    """(particles with no bond, particles outside the largest bonded cluster) for ``count`` particles."""
    import numpy as np
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    degree = np.bincount(pairs.reshape(-1), minlength=count)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(count, count))
    _, labels = connected_components(graph, directed=False)
    largest = np.bincount(labels).max()
    return int((degree == 0).sum()), int(count - largest)


#: the first-touch window of ``pulse_figures``, s: a lone 1 mm sphere's Hertz impact on the plate lasts
#: ~0.15 ms at 2.62 m/s, the pot's pulse ~10-20 ms
FIRST_TOUCH_S = 1e-3
#: ``load_duration_s`` counts outputs whose plate force exceeds this fraction of the largest one
LOAD_FRACTION = 0.1


def pulse_figures(arrays: dict) -> dict:
    """Figures of the plate-force pulse that the summary does not give, and the force trace.

    ``first_touch_peak_N`` / ``later_peak_N``: the largest force over every step within / after
    FIRST_TOUCH_S of the first touch (separates the bottom layer's own impact from the body's pulse);
    ``load_duration_s``: first to last output with a plate force above LOAD_FRACTION of its largest
    (unlike the summary's contact duration, not cut by a layer bouncing off for an output, nor stretched
    by loose particles lying on the plate); ``trace``: time s, output force N, peak force N per output.
    """
    import numpy as np

    t = np.asarray(arrays["time"], dtype=np.float64)
    force = np.asarray(arrays["normal_force"], dtype=np.float64)
    peak = np.asarray(arrays["peak_normal_force"], dtype=np.float64)
    hits = np.flatnonzero(peak > 0.0)
    if hits.size == 0:
        return {
            "first_touch_s": None,
            "first_touch_peak_N": None,
            "later_peak_N": None,
            "load_duration_s": None,
            "trace": None,
        }
    t0 = t[hits[0] - 1] if hits[0] > 0 else t[0]  # the touch happened in the interval ending at hits[0]
    early = (t > t0) & (t <= t0 + FIRST_TOUCH_S + 1e-12)
    late = t > t0 + FIRST_TOUCH_S + 1e-12
    loaded = np.flatnonzero(force > LOAD_FRACTION * force.max()) if force.max() > 0 else np.array([], int)
    return {
        "first_touch_s": float(t0),
        "first_touch_peak_N": float(peak[early].max()) if early.any() else None,
        "later_peak_N": float(peak[late].max()) if late.any() else None,
        "load_duration_s": float(t[loaded[-1]] - t[loaded[0]]) if loaded.size else None,
        "trace": {"time_s": t.tolist(), "force_N": force.tolist(), "peak_N": peak.tolist()},
    }


def run_point(point: dict) -> dict:
    """One drop; returns JSON-able figures (SI except the point's mm), or status 'unstable' / 'bad_input'."""
    from workbench.devices import quiet_warp
    from workbench.drop.scene import pot_particles
    from workbench.drop.setup import DropError, resolve
    from workbench.drop.study import run_replicate
    from workbench.engine import SimulationUnstable

    quiet_warp()
    device = os.environ.get("POT_SENSITIVITY_DEVICE", "cpu")
    t0 = time.perf_counter()
    try:
        rd = resolve(drop_config(point, device))
        t_pack = time.perf_counter()
        particles = pot_particles(rd, point["seed"])  # the same packing run_replicate builds (deterministic)
        pack_s = time.perf_counter() - t_pack
        unbonded, detached = bond_connectivity(len(particles.radius), particles.bond_pairs)
        summary, arrays, _ = run_replicate(rd, seed=point["seed"], progress=False)
    except SimulationUnstable as err:
        return {"status": "unstable", "message": str(err), "wall_time_s": time.perf_counter() - t0}
    except DropError as err:
        return {"status": "bad_input", "message": str(err), "wall_time_s": time.perf_counter() - t0}
    n = summary["particle_count"]
    return {
        "status": "ok",
        "card": summary["card"],
        "assembly": rd.assembly,
        "contact_radius_mm": rd.contact_radius * 1e3,
        "peak_force_N": dict(summary["peak_force_N"]),
        "phases_N": {k: v for k, v in summary.items() if k.endswith("_phases_N") and isinstance(v, dict)},
        "contact_duration_s": summary["contact_duration_s"],
        "particle_count": n,
        "bond_count": summary["bond_count"],
        "unbonded_count": unbonded,
        "detached_count": detached,
        "coordination": 2.0 * summary["bond_count"] / n if n else None,
        "solid_fraction": summary["solid_fraction"],
        "bonds_broken_fraction": summary["bonds_broken_fraction"],
        "rebound_height_m": summary["rebound_height_m"],
        "impulse_Ns": summary["impulse_Ns"],
        "time_step_s": summary["time_step_s"],
        "step_count": summary["step_count"],
        "pack_s": pack_s,
        "wall_time_s": summary["wall_time_s"],
        "notes": summary.get("notes", []),
        **pulse_figures(arrays),
    }


# ---------------------------------------------------------------------------------------------- output


def flat_row(point: dict, groups: list[str], result: dict) -> dict:
    """One flat row: the point, its subsets, the figures; forces as ``<model>_N``, phases as
    ``<name>_<stat>_N`` (e.g. ``tekscan_phases_sd_N``)."""
    row = {k: point[k] for k in POINT_KEYS}
    row["groups"] = "+".join(groups)
    row["status"] = result.get("status")
    for key in (
        "assembly",
        "contact_radius_mm",
        "particle_count",
        "bond_count",
        "unbonded_count",
        "detached_count",
        "coordination",
        "solid_fraction",
    ):
        row[key] = result.get(key)
    for model, value in (result.get("peak_force_N") or {}).items():
        row[f"{model}_N"] = value
    for name, stats in (result.get("phases_N") or {}).items():
        stem = name[: -len("_N")]
        for stat, value in stats.items():
            row[f"{stem}_{stat}_N"] = value
    for key in (
        "first_touch_peak_N",
        "later_peak_N",
        "contact_duration_s",
        "load_duration_s",
        "first_touch_s",
        "bonds_broken_fraction",
        "rebound_height_m",
        "impulse_Ns",
        "time_step_s",
        "step_count",
        "pack_s",
        "wall_time_s",
    ):
        row[key] = result.get(key)
    row["message"] = result.get("message", "")
    return row


def columns(rows: list[dict]) -> list[str]:
    """The union of the rows' keys, in first-seen order."""
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(row))
    return list(seen)


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns(rows), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _fmt(value, digits: int = 2) -> str:
    if value is None or value == "":
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def force_models(rows: list[dict]) -> list[str]:
    return [c for c in columns(rows) if c.endswith("_N") and "_phases_" not in c]


def phase_sets(rows: list[dict]) -> list[str]:
    return sorted({c.rsplit("_", 2)[0] for c in columns(rows) if "_phases_" in c and c.endswith("_mean_N")})


def markdown_tables(rows: list[dict]) -> str:
    """Forces (every measurement model), counts and times; then the phase spreads (mean +- sd [min, max])."""
    models = force_models(rows)
    head = [
        "rc/r",
        "packing",
        "r mm",
        "Rb mm",
        "seed",
        "particles",
        "bonds",
        "unbonded",
        "detached",
        *[m[:-2] + " N" for m in models],
        "contact ms",
        "load ms",
        "wall s",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        contact, load = row.get("contact_duration_s"), row.get("load_duration_s")
        cells = [
            _fmt(row["rc_ratio"]),
            row["packing"],
            _fmt(row["particle_radius_mm"]),
            _fmt(row["bond_radius_mm"], 3),
            str(row["seed"]),
            _fmt(row.get("particle_count")),
            _fmt(row.get("bond_count")),
            _fmt(row.get("unbonded_count")),
            _fmt(row.get("detached_count")),
            *[_fmt(row.get(m)) for m in models],
            _fmt(None if contact is None else contact * 1e3, 1),
            _fmt(None if load is None else load * 1e3, 1),
            _fmt(row.get("wall_time_s"), 0),
        ]
        if row.get("status") != "ok":
            cells[-1] = f"{row.get('status')}"
        lines.append("| " + " | ".join(cells) + " |")
    sets = phase_sets(rows)
    if sets:
        lines += ["", "Phase spreads (N): mean +- sd [min, max] over the model's phases", ""]
        head = ["rc/r", "packing", "r mm", "Rb mm", "seed", *sets]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in rows:
            cells = [
                _fmt(row["rc_ratio"]),
                row["packing"],
                _fmt(row["particle_radius_mm"]),
                _fmt(row["bond_radius_mm"], 3),
                str(row["seed"]),
            ]
            for s in sets:
                mean, sd, lo, hi = (row.get(f"{s}_{stat}_N") for stat in ("mean", "sd", "min", "max"))
                cells.append("-" if mean is None else f"{mean:.2f} +- {_fmt(sd)} [{_fmt(lo)}, {_fmt(hi)}]")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="two points only (rc/r 1.1, r 1 mm, both packings)")
    ap.add_argument(
        "--workers", type=int, default=2, help="drops at a time (default 2; the machine has 2 cores)"
    )
    ap.add_argument("--out", type=Path, default=Path("pot_model_sensitivity.csv"), help=".csv or .json file")
    ap.add_argument(
        "--radii",
        type=float,
        nargs="+",
        default=list(RADII_MM),
        help="particle radii of the radius sweep, mm (default 0.75 1.0 1.5 2.0)",
    )
    ap.add_argument("--default-ratio", type=float, default=1.1, help="rc/r of the radius sweep and seeds")
    ap.add_argument(
        "--default-packing", choices=PACKINGS, default="simple_cubic", help="packing of the seed replicates"
    )
    ap.add_argument(
        "--subsets",
        nargs="+",
        choices=("ratio", "radius", "seeds"),
        default=["ratio", "radius", "seeds"],
        help="which subsets of the default grid to run",
    )
    ap.add_argument("--device", default="cpu", help="'cpu' or 'cuda:N'")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be at least 1, got {args.workers}")
    if args.out.suffix.lower() not in (".csv", ".json"):
        ap.error(f"--out must end in .csv or .json, got {args.out}")
    if not args.out.parent.is_dir() and str(args.out.parent):
        ap.error(f"--out: folder {args.out.parent} does not exist")
    if args.default_ratio not in RATIOS:
        ap.error(f"--default-ratio must be one of {', '.join(map(str, RATIOS))}, got {args.default_ratio}")
    if any(r <= 0 for r in args.radii):
        ap.error("--radii must be positive lengths in mm")

    from workbench.executors import run_points

    radii = sorted(set(args.radii))
    subsets = (
        quick_points()
        if args.quick
        else {
            k: v
            for k, v in grid_points(radii, args.default_ratio, args.default_packing).items()
            if k in args.subsets
        }
    )
    points: list[dict] = []
    groups: dict[str, list[str]] = {}
    for name, pts in subsets.items():
        for p in pts:
            key = json.dumps(p, sort_keys=True)
            if key not in groups:
                points.append(p)
                groups[key] = []
            groups[key].append(name)
    os.environ["POT_SENSITIVITY_DEVICE"] = args.device  # inherited by the spawned workers
    checkpoint = args.out.with_suffix(args.out.suffix + ".jsonl")
    print(
        f"{len(points)} drops, {args.workers} at a time; checkpoint {checkpoint}; "
        f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    results = run_points(
        run_point,
        points,
        checkpoint=checkpoint,
        workers=args.workers,
        progress=sys.stderr.isatty(),
        label="pot model sensitivity",
    )
    wall = time.perf_counter() - t0
    rows = [
        flat_row(p, groups[json.dumps(p, sort_keys=True)], r) for p, r in zip(points, results, strict=True)
    ]

    from workbench.atomic import atomic_write

    if args.out.suffix.lower() == ".csv":
        atomic_write(args.out, to_csv(rows))
    else:
        meta = {
            "git_commit": _git_commit(),
            "machine": platform.node(),
            "cpu_count": os.cpu_count(),
            "workers": args.workers,
            "device": args.device,
            "target_N": TARGET_N,
            "subsets": list(subsets),
            "wall_s": wall,
        }
        for row, result in zip(rows, results, strict=True):  # per drop, JSON only
            row["notes"] = result.get("notes")
            row["trace"] = result.get("trace")
        atomic_write(args.out, json.dumps({"meta": meta, "rows": rows}))
    print(markdown_tables(rows))
    print(
        f"\n{len(rows)} drops in {wall:.0f} s wall ({args.workers} workers); written to {args.out}",
        file=sys.stderr,
    )
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
