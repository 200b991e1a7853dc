"""Vestibular perception models: otolith (specific force) and semicircular canals (rates).

Both act per body axis on cues at the pilot's head, for the aircraft and for the cab alike,
so that cue metrics can compare what a pilot would perceive in each.
"""

from washout_sim.perception.canals import CanalParams, SemicircularCanals
from washout_sim.perception.otolith import Otolith, OtolithParams
from washout_sim.perception.thresholds import AXES, PerceptionThresholds, scoring_thresholds
from washout_sim.perception.vestibular import perceive

__all__ = [
    "AXES",
    "CanalParams",
    "Otolith",
    "OtolithParams",
    "PerceptionThresholds",
    "SemicircularCanals",
    "perceive",
    "scoring_thresholds",
]
