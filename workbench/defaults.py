"""Defaults shared by the pot studies (drop, rebound, incline, impact); no heavy imports."""

#: the pot studies' automatic time step as a fraction of the Rayleigh step: the largest fraction at which
#: the default drop's `sampled` force and restitution stay within 0.5 % of a run at 5 %
#: (benchmarks/timestep_convergence.py, docs/architecture.md). The engine's Hertz bound (1/10 of the
#: contact time at the fastest initial speed) still applies and sets the default pot's step (11.1 us,
#: against 8.33 us at 0.1). Engine scenes (`workbench run`, EngineOptions) keep 0.1.
STUDY_RAYLEIGH_FRACTION = 0.3
