"""Closed-form stand-ins for the drop simulation, for the calibration runner tests.

They read the card the runner derived for a design point, so they check that each point's factor
values reach the simulated card. Picklable (module level), so spawned workers can import them.
"""

from __future__ import annotations

import json
import math
import sys

# factor name -> (card path, low, high): the ranges of the paper's Table 3 (SI; bond radius in m)
FACTORS = {
    "X1": ("interactions.q235-steel.restitution", 0.18, 0.27),
    "X2": ("interactions.q235-steel.static_friction", 0.73, 0.85),
    "X3": ("interactions.q235-steel.rolling_friction", 0.20, 0.50),
    "X4": ("interactions.sunflower-pot-50.restitution", 0.29, 0.37),
    "X9": ("bond.radius", 1.32e-3, 2.20e-3),
}


def factors_toml(*names: str) -> str:
    """The plan's ``[[factors]]`` tables for these factors of FACTORS, as TOML text."""
    rows = [(n, *FACTORS[n]) for n in names]
    return "".join(
        f'\n[[factors]]\nname = "{n}"\npath = "{path}"\nlow = {low!r}\nhigh = {high!r}\n'
        for n, path, low, high in rows
    )


def coded(card, name: str) -> float:
    path, low, high = FACTORS[name]
    return (card.get(path) - 0.5 * (low + high)) / (0.5 * (high - low))


def noise(seed: int) -> float:
    """A deterministic 'packing' scatter of a few hundredths of a newton per seed."""
    return 0.02 * math.sin(12.9898 * (seed + 1))


def quadratic_force(card, u: dict[str, float], seed: int) -> float:
    """F = 12 + 1.5 u2 + 1.0 u4 + 3.0 u9 + 0.3 u2 u4 - 0.4 u9^2 + noise (N); X1, X3 have no effect."""
    return (12.0 + 1.5 * u["X2"] + 1.0 * u["X4"] + 3.0 * u["X9"] + 0.3 * u["X2"] * u["X4"]
            - 0.4 * u["X9"] ** 2 + noise(seed))


def quadratic(card, drop: dict, seed: int, measurement_model: str, device: str) -> dict:
    u = {n: coded(card, n) for n in FACTORS}
    return {"response": quadratic_force(card, u, seed), "summary": {"coded": u, "device": device}}


def cubic(card, drop: dict, seed: int, measurement_model: str, device: str) -> dict:
    """The quadratic response plus a cubic term in X9 that no quadratic model can capture."""
    u = {n: coded(card, n) for n in FACTORS}
    return {"response": quadratic_force(card, u, seed) + 2.5 * (u["X9"] + 0.2) ** 3, "summary": {}}


def failing(card, drop: dict, seed: int, measurement_model: str, device: str) -> dict:
    if coded(card, "X9") > 0.5 and coded(card, "X2") > 0.5:
        raise RuntimeError("simulation unstable (stand-in)")
    return quadratic(card, drop, seed, measurement_model, device)


def cli_command(args: list[str]) -> list[str]:
    """The `workbench` command line with ``args``, run by this interpreter (for subprocess tests)."""
    return [sys.executable, "-c", "from workbench.cli.main import main; main()", *args]


def comparable_summary(summary: dict) -> dict:
    """A calibration summary without what differs between equal runs (timings, the card's folder)."""
    summary = json.loads(json.dumps(summary))
    summary.pop("timing_s")
    summary["card"].pop("path")
    return summary


# --- stand-in responses of calibrations with several targets (workbench.calibration.responses) -------

#: linear stand-ins: force = 12 + 3 u2 + 1 u4 (N), restitution = 0.3 + 0.04 u4, plus packing scatter
LINEAR = {"force": (12.0, 3.0, 1.0), "restitution": (0.3, 0.0, 0.04)}
#: the packing scatter amplitudes (sd of a sine over seeds is amplitude / sqrt(2))
SCATTER = {"force": 0.05, "restitution": 0.002}


def linear_value(kind: str, u2: float, u4: float, seed: int) -> float:
    a, b2, b4 = LINEAR[kind]
    return a + b2 * u2 + b4 * u4 + SCATTER[kind] * math.sin(12.9898 * (seed + 1) + (kind == "force"))


def lin_force(card, settings, seed, *, surface, measurement_model, device) -> float:
    return linear_value("force", coded(card, "X2"), coded(card, "X4"), seed)


def lin_restitution(card, settings, seed, *, surface, measurement_model, device) -> float:
    return linear_value("restitution", coded(card, "X2"), coded(card, "X4"), seed)


def slow_lin_force(card, settings, seed, *, surface, measurement_model, device) -> float:
    """lin_force taking a few tenths of a second, unevenly (so a kill lands inside a round)."""
    import time

    time.sleep(0.15 + 0.3 * ((seed * 7) % 5) / 4)
    return lin_force(card, settings, seed, surface=surface, measurement_model=measurement_model,
                     device=device)


def register_standins() -> None:
    """Register the stand-ins as responses ``lin_force``, ``lin_restitution``, ``slow_lin_force``."""
    from workbench.calibration.responses import register_response

    register_response("lin_force", lin_force, "peak_impact_force")
    register_response("lin_restitution", lin_restitution, "restitution")
    register_response("slow_lin_force", slow_lin_force, "peak_impact_force")


def standin_cli_command(args: list[str]) -> list[str]:
    """`workbench` with the stand-in responses registered, run by this interpreter (subprocess tests)."""
    here = str(__import__("pathlib").Path(__file__).resolve().parent)
    code = (f"import sys; sys.path.insert(0, {here!r}); import runfns; runfns.register_standins(); "
            "from workbench.cli.main import main; main()")
    return [sys.executable, "-c", code, *args]
