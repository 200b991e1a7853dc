"""Orchestration: the motion loop and what runs it.

- :mod:`~washout_sim.run.loop`: :class:`MotionLoop`, one loop step (cueing, limiter,
  platform, cab cues) online or a block at a time, and a run's metadata.
- :mod:`~washout_sim.run.motion_worker`: the motion side and its recorder, in a forked
  process beside the flight or in this one.
- :mod:`~washout_sim.run.cues_input`: recorded aircraft cues in (CSV, a recording).
- :mod:`~washout_sim.run.files`: a run's output checked, its recorder, the files it replaces,
  what it produced (:class:`RunResult`).

- :mod:`~washout_sim.run.runs`: whole runs, ``fly`` (:func:`fly_scenario`; paced, it is
  given its pacing by the caller) and ``replay`` (:func:`replay_cues`).

``live`` is :mod:`washout_sim.realtime.live`.
"""
