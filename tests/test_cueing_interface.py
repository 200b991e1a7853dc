"""The cueing interface: any algorithm, even plain Python, flies through the loop safely.

A small algorithm written here in Python (no kernel) is registered at run time, named in a
washout TOML and flown on a real JSBSim scenario through the CLI's ``fly``: its own fields
are in the recording, the platform's limits hold, and a hostile variant (absurd and NaN
commands) cannot take the platform past them either -- safety never depends on the
algorithm. The classical washout behind the interface is pinned separately, bit for bit
(tests/test_recording_digests.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from washout_sim.cueing import CueingAlgorithm, registry
from washout_sim.cueing.loader import cueing_from_toml, load_cueing
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.layout import Layout
from washout_sim.infra.toml_reader import TableReader
from washout_sim.maths.frames import G
from washout_sim.platform import load_platform
from washout_sim.record import read_recording
from washout_sim.run.runs import fly_scenario


@dataclass(frozen=True)
class ToyParams:
    """A first-order high-pass of the surge specific force into surge position."""

    gain_m_per_mps2: float = 0.05
    tau_s: float = 1.0
    hostile_after_s: float = -1.0  # >= 0: from then on, command absurd and NaN poses
    algorithm: str = "toy"
    base: str = "toy"

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        return math.radians(3.0)


class ToyCueing(CueingAlgorithm):
    name = "toy"
    layout = Layout("toy", [("position_B", 3), ("attitude", 3), ("surge_cue", ())])
    record_fields = (("position", "position_B"), ("attitude", "attitude"), ("surge", "surge_cue"))
    units = {"surge": "m/s^2, high-passed f_x"}

    def __init__(self, params: ToyParams, dt: float, geometry) -> None:
        self.params, self.dt = params, dt
        self.out = self.layout.zeros()
        self.reset()

    def reset(self, f_A=None, w_A=None) -> bool:
        self.out[:] = 0.0
        self.k, self.x_prev, self.hp, self.scaled = 0, 0.0, 0.0, []
        if f_A is None or not np.isfinite(f_A).all():
            return False
        self.x_prev = float(f_A[0])  # steady state of a held sample: the high-pass at 0
        return True

    def step(self, f_A, w_A) -> bool:
        v = self.view()
        if not (np.isfinite(f_A).all() and np.isfinite(w_A).all()):
            return True
        a = self.params.tau_s / (self.params.tau_s + self.dt)
        self.hp = a * (self.hp + float(f_A[0]) - self.x_prev)
        self.x_prev = float(f_A[0])
        v["surge_cue"] = self.hp
        v["position_B"][0] = self.params.gain_m_per_mps2 * self.hp
        hostile = self.params.hostile_after_s
        if hostile >= 0.0 and self.k * self.dt >= hostile:
            v["position_B"][:] = (1e6, -1e6, 1e9) if self.k % 7 else (math.nan,) * 3
            v["attitude"][:] = (40.0, -1e3, math.inf)
        self.k += 1
        return False

    def apply_limit(self, scale: float) -> None:
        self.scaled.append(scale)
        self.hp *= scale if scale > 0.0 else 0.0


def _from_dict(data, *, file=None, text=None) -> ToyParams:
    r = TableReader(data, file=file, text=text)
    r.string("algorithm", "toy")
    r.string("base", "toy")
    t = r.table("toy")
    p = ToyParams(
        gain_m_per_mps2=t.number("gain_m_per_mps2", 0.05),
        tau_s=t.number("tau_s", 1.0),
        hostile_after_s=t.number("hostile_after_s", -1.0),
    )
    t.check_unknown()
    r.check_unknown()
    return p


def _to_dict(p: ToyParams) -> dict:
    keys = ("gain_m_per_mps2", "tau_s", "hostile_after_s")
    return {"algorithm": "toy", "base": "toy", "toy": {k: getattr(p, k) for k in keys}}


@pytest.fixture(scope="module", autouse=True)
def toy_registered():
    spec = registry.AlgorithmSpec(
        name="toy",
        presets={"toy": ToyParams()},
        params_from_dict=_from_dict,
        params_to_dict=_to_dict,
        make=ToyCueing,
    )
    registry.register(spec)
    yield spec
    registry._REGISTERED.pop("toy")


def test_registry_knows_the_bundled_algorithms():
    assert registry.algorithm_names()[0] == "classical"
    loop_algo = registry.make_cueing(load_cueing("paper"), 1 / 120, load_platform("default"))
    assert loop_algo.name == "classical" and loop_algo.compiled is not None
    assert {"paper", "simona", "toy"} <= set(registry.presets())
    with pytest.raises(ValueError, match="already registered"):
        registry.register(registry.algorithm_spec("toy"))


def test_washout_file_picks_the_algorithm_and_its_keys_are_checked(tmp_path):
    p = cueing_from_toml('algorithm = "toy"\n[toy]\ntau_s = 2.0\n', file="w.toml")
    assert isinstance(p, ToyParams) and p.tau_s == 2.0
    with pytest.raises(ConfigError) as err:
        cueing_from_toml('algorithm = "toy"\n[toy]\ntau = 2.0\n', file="w.toml")
    assert err.value.key == "toy.tau" and err.value.line == 3
    with pytest.raises(ConfigError) as err:
        cueing_from_toml('algorithm = "nope"\n', file="w.toml")
    assert err.value.key == "algorithm" and "classical" in err.value.reason


def _fly(tmp_path, toml: str, scenario: str = "level-to-climb"):
    w = tmp_path / "toy.toml"
    w.write_text(toml)
    out = tmp_path / "toy.mcap"
    res = fly_scenario(scenario, washout=w, output=out, rerun="off", progress=False)
    return res, read_recording(out)


def _assert_within_limits(rec, geom):
    act = rec.signals["/platform/actuators"]
    c, L = act["commanded_length"], act["length"]
    lo, hi = geom.usable_stroke_m
    tol = 1e-9
    assert np.isfinite(c).all() and np.isfinite(L).all()
    assert (c >= lo - tol).all() and (c <= hi + tol).all()
    assert (L >= geom.min_length_m - tol).all() and (L <= geom.max_length_m + tol).all()
    assert (np.abs(act["velocity"]) <= geom.max_velocity_mps * (1 + 1e-9)).all()
    assert (np.abs(act["acceleration"]) <= geom.max_acceleration_mps2 * (1 + 1e-9)).all()


def test_a_python_algorithm_flies_a_real_scenario_and_is_recorded(tmp_path):
    res, rec = _fly(tmp_path, 'algorithm = "toy"\n[toy]\ngain_m_per_mps2 = 0.08\n')
    assert res.end_kind == "completed"
    cmd = rec.signals["/washout/command"]
    assert set(cmd) == {"position", "attitude", "surge", "input_fault"}
    assert "tilt" not in cmd  # fields it does not have are absent, not zeros
    # its own field is what it says: position x = gain * surge cue, both moving
    np.testing.assert_array_equal(cmd["position"][:, 0], 0.08 * cmd["surge"])
    assert np.abs(cmd["surge"]).max() > 0.1
    # a level-to-climb pull-up: forward specific force first, so the cab surges forward
    k = int(np.argmax(np.abs(cmd["surge"])))
    assert np.sign(cmd["position"][k, 0]) == np.sign(cmd["surge"][k])
    _assert_within_limits(rec, load_platform("default"))
    assert rec.metadata["run"]["washout.algorithm"] == '"toy"'
    assert res.metrics is not None  # the summary does without tilt


def test_a_hostile_python_algorithm_cannot_pass_the_limits(tmp_path):
    res, rec = _fly(tmp_path, 'algorithm = "toy"\n[toy]\nhostile_after_s = 5.0\n')
    kinds = [e["kind"] for e in rec.events]
    assert "fault_nonfinite" in kinds and "park" in kinds  # the first absurd command parks it
    _assert_within_limits(rec, load_platform("default"))
    pose = rec.signals["/platform/pose"]
    assert pose["parked"][-1] == 1.0
    t = rec.log_time_ns["/platform/pose"] / 1e9
    assert (pose["parked"][t < 5.0] == 0.0).all()


def test_step_and_block_agree_for_a_python_algorithm():
    from washout_sim.run.loop import MotionLoop

    geom, dt = load_platform("default"), 1 / 120
    rng = np.random.default_rng(3)
    n = 400
    f = np.column_stack([3.0 * np.sin(np.arange(n) * 0.05), np.zeros(n), np.full(n, -G)])
    f += 0.2 * rng.standard_normal((n, 3))
    w = 0.1 * rng.standard_normal((n, 3))
    a, b = MotionLoop(ToyParams(), geom, dt), MotionLoop(ToyParams(), geom, dt)
    blk = a.run_block(f, w)
    for k in range(n):
        out, po = b.step(f[k], w[k])
        np.testing.assert_array_equal(blk.cueing[k], b.cueing.out)
        np.testing.assert_array_equal(blk.platform[k], b.platform.out_flat)


def test_an_algorithm_without_a_commanded_attitude_is_refused():
    from washout_sim.run.loop import MotionLoop

    class NoAttitude(ToyCueing):
        layout = Layout("no attitude", [("position_B", 3), ("surge_cue", ())])

    spec = registry.algorithm_spec("toy")
    registry._REGISTERED["toy"] = registry.AlgorithmSpec(
        "toy", spec.presets, spec.params_from_dict, spec.params_to_dict, NoAttitude
    )
    try:
        with pytest.raises(TypeError, match="attitude"):
            MotionLoop(ToyParams(), load_platform("default"), 1 / 120)
    finally:
        registry._REGISTERED["toy"] = spec
