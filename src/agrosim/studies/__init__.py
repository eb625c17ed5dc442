"""Studies built on the engines: audit, agreement, reproduction, robustness, sweeps, modes.

The paper's audit, engine agreement, the reproduction (claims, factorial, fit), the
compensations' robustness and frontier, parameter sweeps, damped-sine fits of the ring, the
modal map, MuJoCo's finite-difference linearisation, the input-shaping study and pick cycles
(agrosim's planner against a time-optimal baseline). May import
:mod:`agrosim.engines` and everything below it; never :mod:`agrosim.outputs`.
"""
