"""Vestibular perception models: otolith (specific force) and semicircular canals (rates).

Both act per body axis on cues at the pilot's head, for the aircraft and for the cab alike,
so that cue metrics can compare what a pilot would perceive in each.
"""

from washout_sim.infra.lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim.infra.lazy)
_EXPORTS = {
    "CanalParams": ".canals",
    "SemicircularCanals": ".canals",
    "Otolith": ".otolith",
    "OtolithParams": ".otolith",
    "AXES": ".thresholds",
    "PerceptionThresholds": ".thresholds",
    "scoring_thresholds": ".thresholds",
    "perceive": ".vestibular",
}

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

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
