"""Shared mathematics: no state, no I/O.

- :mod:`~washout_sim.maths.frames`: frames, rotations, Euler rates, gravity.
- :mod:`~washout_sim.maths.lti`: linear filter design and discretisation (numpy only).
"""
