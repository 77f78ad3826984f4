"""Engine options (``EngineOptions``) and the errors the engine raises."""

from dataclasses import dataclass

from workbench.defaults import RAYLEIGH_FRACTION

DAMPING_MODES = ("edem", "no_attraction")
ROLLING_MODES = ("edem", "rvd", "none")


class SimulationUnstable(RuntimeError):
    """A run went unstable. The message names the step, the time and the likely cause."""

    def __init__(self, message: str, step: int, time: float, cause: str):
        super().__init__(message)
        self.step = step
        self.time = time
        self.cause = cause

    def __reduce__(self):
        # Rebuild with all four arguments, so the error survives pickling to and from worker processes.
        return (type(self), (str(self), self.step, self.time, self.cause))


@dataclass
class EngineOptions:
    """Solver settings.

    time_step: s, or None for ``rayleigh_fraction`` x Rayleigh step of the smallest particle, also bounded
        by 1/10 of the Hertz contact time at the fastest initial speed and 1/20 of the shortest bond
        oscillation period (see ``workbench.engine.timestep``).
    rayleigh_fraction: fraction of the Rayleigh step (0 < f <= 1; default 0.3, ``workbench.defaults``;
        EDEM users typically take 0.2-0.4).
    damping: "edem" (default): EDEM's damping, the total normal force may turn attractive while the
        spheres separate - this is what EDEM does and what makes its beta give the input restitution;
        "no_attraction": the total normal force is clipped at zero (the realised restitution is then
        higher than the input for low e).
    rolling: "edem" (standard, type A directional constant torque), "rvd" (relative velocity dependent)
        or "none".
    neighbor_skin: m, Verlet skin; None: 0.6 x the smallest particle radius.
    max_overlap_ratio: an overlap deeper than this x R* stops the run as unstable (default 1.0: the soft
        paper pot legitimately reaches 0.63 R* in pot-pot contacts at R = 0.75 mm).
    check_interval: steps between stability checks (also checked at every output).
    local_damping: Cundall's local (non-viscous) damping coefficient in [0, 1) of PFC, for quasi-static
        loading; 0 (default, what EDEM does) switches it off.
    """

    time_step: float | None = None
    rayleigh_fraction: float = RAYLEIGH_FRACTION
    damping: str = "edem"
    rolling: str = "edem"
    neighbor_skin: float | None = None
    max_overlap_ratio: float = 1.0
    check_interval: int = 256
    local_damping: float = 0.0

    def validate(self) -> None:
        if self.time_step is not None and not (self.time_step > 0.0):
            raise ValueError(
                f"EngineOptions.time_step must be > 0 s or None (automatic), got {self.time_step}"
            )
        if not (0.0 < self.rayleigh_fraction <= 1.0):
            raise ValueError(
                f"EngineOptions.rayleigh_fraction must be in (0, 1], got {self.rayleigh_fraction}"
            )
        if self.damping not in DAMPING_MODES:
            raise ValueError(f"EngineOptions.damping must be one of {DAMPING_MODES}, got {self.damping!r}")
        if self.rolling not in ROLLING_MODES:
            raise ValueError(f"EngineOptions.rolling must be one of {ROLLING_MODES}, got {self.rolling!r}")
        if self.neighbor_skin is not None and not (self.neighbor_skin > 0.0):
            raise ValueError(f"EngineOptions.neighbor_skin must be > 0 m or None, got {self.neighbor_skin}")
        if not (self.max_overlap_ratio > 0.0):
            raise ValueError(f"EngineOptions.max_overlap_ratio must be > 0, got {self.max_overlap_ratio}")
        if not (0.0 <= self.local_damping < 1.0):
            raise ValueError(f"EngineOptions.local_damping must be in [0, 1), got {self.local_damping}")
        if int(self.check_interval) < 1:
            raise ValueError(f"EngineOptions.check_interval must be >= 1, got {self.check_interval}")
