"""Defaults shared by the engine and the pot studies (drop, rebound, incline, impact); no heavy imports."""

#: the automatic time step as a fraction of the Rayleigh step of the smallest particle: the largest
#: fraction at which the default drop's `sampled` force and restitution stay within 0.5 % of a run at 5 %
#: and every verification test passes (benchmarks/timestep_convergence.py, docs/architecture.md, time
#: step). The engine's Hertz bound (1/10 of the contact time at the fastest initial speed) and bond bound
#: still apply; the Hertz bound sets the default pot's step (11.1 us, against 8.33 us at 0.1).
RAYLEIGH_FRACTION = 0.3
