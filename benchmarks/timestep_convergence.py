"""Time-step convergence of the drop: every reading at fractions of the Rayleigh step, against the smallest.

Runs the default drop (the built-in pot card, one packing seed, so every fraction sees the same pot) with
the time step set to f x the Rayleigh step of the pot's spheres (shortened so it divides the 0.1 ms
output interval), for each f of ``--fractions``, bypassing the engine's other automatic bounds (the
Hertz contact-time and bond-period bounds are printed beside, so you see which one a default would hit).
Prints per fraction: the step, `sampled`, `instantaneous`, `tekscan` and frame-average forces, the
restitution (mass centre), bonds broken, wall time, and each reading's deviation from the smallest
fraction's in per cent. The default step should be the largest fraction whose `sampled` force and
restitution stay within 0.5 % of the converged run (docs/architecture.md, time step).

    python benchmarks/timestep_convergence.py --workers 2 --out ts.json --markdown ts.md
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

READINGS = ("sampled", "instantaneous", "tekscan", "tekscan_frame_average")


def _bounds(card: str | None, seed: int) -> dict:
    """The pot's Rayleigh step and the engine's automatic bounds (s), from one finalize of the drop."""
    from workbench.drop import DropConfig
    from workbench.drop.scene import build_scene, pot_particles
    from workbench.drop.setup import resolve

    rd = resolve(DropConfig(**({"card": card} if card else {})))
    model = build_scene(rd, pot_particles(rd, seed)).finalize(device="cpu")
    return {**model.time_step_bounds, "rayleigh_time_step": model.rayleigh_time_step, "card": rd.pot.ref}


def _run(args: tuple) -> dict:
    card, seed, fraction, rayleigh = args
    from workbench.drop import DropConfig, run_drop
    from workbench.drop.scene import commensurate_step

    output_interval = 1e-4
    step = commensurate_step(fraction * rayleigh, output_interval)
    cfg = DropConfig(
        **({"card": card} if card else {}),
        seed=seed,
        time_step_s=step,
        output_interval_ms=output_interval * 1e3,
    )
    t0 = time.perf_counter()
    s = run_drop(cfg, progress=False).summary
    return {
        "fraction": fraction,
        "time_step_s": step,
        "force_N": {k: s["peak_force_N"][k] for k in READINGS},
        "restitution": s.get("restitution_coefficient"),
        "bonds_broken_fraction": s["bonds_broken_fraction"],
        "steps": s["step_count"],
        "wall_s": time.perf_counter() - t0,
    }


def _deviation(value, reference):
    if value is None or reference in (None, 0):
        return None
    return 100.0 * (value - reference) / reference


def analyse(rows: list[dict]) -> list[dict]:
    """Each row with ``deviation_pct``: every reading against the smallest fraction's (the reference)."""
    rows = sorted(rows, key=lambda r: r["fraction"])
    ref = rows[0]
    for r in rows:
        dev = {k: _deviation(r["force_N"][k], ref["force_N"][k]) for k in READINGS}
        dev["restitution"] = _deviation(r["restitution"], ref["restitution"])
        r["deviation_pct"] = dev
    return rows


def markdown(rows: list[dict], bounds: dict) -> str:
    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    lines = [
        f"Pot {bounds['card']}: Rayleigh step {bounds['rayleigh_time_step'] * 1e6:.2f} us; engine bounds "
        + ", ".join(f"{k} {bounds[k] * 1e6:.2f} us" for k in ("rayleigh", "hertz", "bond")),
        "",
        "| f | dt us | sampled N | dev % | instantaneous N | dev % | tekscan N | dev % | frame avg N | dev % "
        "| e | dev % | bonds broken | wall s |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        d, F = r["deviation_pct"], r["force_N"]
        cells = [f"{r['fraction']:.2f}", f"{r['time_step_s'] * 1e6:.2f}"]
        for k in READINGS:
            cells += [f(F[k], ".3f"), f(d[k], "+.2f")]
        cells += [f(r["restitution"], ".4f"), f(d["restitution"], "+.2f"),
                  f"{r['bonds_broken_fraction']:.4f}",
                  f"{r['wall_s']:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.05, 0.1, 0.15, 0.2, 0.3, 0.4])
    ap.add_argument("--card", default=None, help="pot card NAME[@VERSION] (default: the built-in latest)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--markdown", type=Path)
    a = ap.parse_args(argv)
    if any(not 0.0 < x <= 1.0 for x in a.fractions):
        ap.error("--fractions: each must be in (0, 1]")
    bounds = _bounds(a.card, a.seed)
    jobs = [(a.card, a.seed, x, bounds["rayleigh_time_step"]) for x in sorted(a.fractions)]
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        rows = analyse(list(pool.map(_run, jobs)))
    text = markdown(rows, bounds)
    print(text)
    if a.out:
        a.out.write_text(json.dumps({"bounds": bounds, "rows": rows}, indent=1))
    if a.markdown:
        a.markdown.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
