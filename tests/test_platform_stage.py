"""The platform stage end to end: cab cues and their signs, run == step, outputs, events,
and the named layouts and event records its kernel works on."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from washout_sim.maths.frames import G, euler_rates_to_body_rates, euler_to_matrix, g_B
from washout_sim.platform import (
    EVENT_KINDS,
    CabCues,
    Event,
    PlatformStage,
    ik,
    load_platform,
)
from washout_sim.platform.events import EVENT_CAPACITY, EVENT_QUEUE, event_push, take_records
from washout_sim.platform.stage import OUTPUT, STAGE, stage_step

DT = 1.0 / 120.0


@pytest.fixture(scope="module")
def geom():
    return load_platform("default")


def hold(geom, disp, n=600):
    """A constant command ``neutral + disp`` (6,) for n steps: p_BP_B (n, 3), attitude (n, 3)."""
    q = np.tile(geom.neutral_pose + np.asarray(disp, float), (n, 1))
    return q[:, :3], q[:, 3:]


# -- cab cues -------------------------------------------------------------------------------


def test_neutral_at_rest_feels_level_rest(geom):
    r = PlatformStage(geom, DT).run(*hold(geom, np.zeros(6), 50))
    np.testing.assert_allclose(r.cab_specific_force, np.tile([0, 0, -G], (50, 1)), atol=1e-9)
    np.testing.assert_allclose(r.cab_angular_velocity, 0.0, atol=1e-12)
    assert np.all(r.scale == 1.0) and not r.parked.any() and r.events == []


@pytest.mark.parametrize("theta_deg", [-8.0, 3.0, 10.0])
def test_static_pitch_up_gives_forward_specific_force(geom, theta_deg):
    th = math.radians(theta_deg)
    r = PlatformStage(geom, DT).run(*hold(geom, [0, 0, 0, 0, th, 0]))
    f = r.cab_specific_force[-1]
    # ARCHITECTURE sec. 2: nose up by theta -> f_x = +g sin(theta)
    np.testing.assert_allclose(f, [G * math.sin(th), 0.0, -G * math.cos(th)], atol=1e-6)
    np.testing.assert_allclose(r.pose[-1], geom.neutral_pose + [0, 0, 0, 0, th, 0], atol=1e-8)
    np.testing.assert_allclose(r.cab_angular_velocity[-1], 0.0, atol=1e-7)


@pytest.mark.parametrize("phi_deg", [-6.0, 9.0])
def test_static_roll_right_gives_negative_lateral_specific_force(geom, phi_deg):
    ph = math.radians(phi_deg)
    r = PlatformStage(geom, DT).run(*hold(geom, [0, 0, 0, ph, 0, 0]))
    f = r.cab_specific_force[-1]
    # roll right by phi -> f_y = -g sin(phi)
    np.testing.assert_allclose(f, [0.0, -G * math.sin(ph), -G * math.cos(ph)], atol=1e-6)


def test_cues_of_a_constant_acceleration_are_exact():
    """p = a t^2 / 2 at a fixed attitude: the central difference is exact for quadratics."""
    g = load_platform("default")
    cues = CabCues(g, DT)
    a_B = np.array([1.5, -0.7, 0.4])
    e = np.array([0.05, -0.08, 0.1])
    R = euler_to_matrix(e)
    for k in range(1, 6):
        t = k * DT
        pose = np.concatenate([g.neutral_p_BP_B + 0.5 * a_B * t * t, e])
        cues.update(pose.tolist(), R.ravel().tolist())
    np.testing.assert_allclose(cues.f_P, R.T @ (a_B - g_B()), atol=1e-9)
    np.testing.assert_allclose(cues.w_P, 0.0, atol=1e-12)


def test_cab_rates_are_seed_eq3_of_the_euler_rates():
    g = load_platform("default")
    cues = CabCues(g, DT)
    e0 = np.array([0.1, -0.2, 0.3])
    edot = np.array([0.3, -0.2, 0.5])  # constant Euler rates: the central difference is exact
    for k in range(3):
        e = e0 + edot * k * DT
        cues.update(
            np.concatenate([g.neutral_p_BP_B, e]).tolist(), euler_to_matrix(e).ravel().tolist()
        )
    e_mid = e0 + edot * DT
    np.testing.assert_allclose(cues.w_P, euler_rates_to_body_rates(e_mid, edot), atol=1e-12)


def test_head_offset_adds_the_tangential_and_centripetal_terms():
    """Pitch oscillation about the platform origin, head 1 m above it: f at the head."""
    g = load_platform("default")
    cues = CabCues(g, DT)
    A, W = 0.1, 3.0
    r = g.pilot_head_m
    for k in range(3):
        th = A * math.sin(W * k * DT)
        e = np.array([0.0, th, 0.0])
        cues.update(
            np.concatenate([g.neutral_p_BP_B, e]).tolist(), euler_to_matrix(e).ravel().tolist()
        )
    t = DT  # the cues are estimates at the middle sample
    th, thd, thdd = A * math.sin(W * t), A * W * math.cos(W * t), -A * W * W * math.sin(W * t)
    Ry = euler_to_matrix([0, th, 0])
    dR = np.array([[-math.sin(th), 0, math.cos(th)], [0, 0, 0], [-math.cos(th), 0, -math.sin(th)]])
    d2R = np.array([[-math.cos(th), 0, -math.sin(th)], [0, 0, 0], [math.sin(th), 0, -math.cos(th)]])
    a_head = (dR * thdd + d2R * thd**2) @ r
    expected = Ry.T @ (a_head - g_B())
    np.testing.assert_allclose(cues.f_P, expected, atol=2e-3)  # O(dt^2) of central differences
    np.testing.assert_allclose(cues.w_P, [0, thd, 0], rtol=1e-3)


# -- outputs, run and step --------------------------------------------------------------------


def sine_command(geom, n, scale=1.0):
    t = np.arange(n) * DT
    q = np.tile(geom.neutral_pose, (n, 1))
    q[:, 0] += scale * 0.1 * (1 - np.cos(2 * np.pi * 0.5 * t))
    q[:, 1] += scale * 0.05 * np.sin(2 * np.pi * 0.3 * t) ** 2
    q[:, 2] += scale * 0.05 * (1 - np.cos(2 * np.pi * 0.7 * t))
    q[:, 3] += scale * 0.05 * np.sin(2 * np.pi * 0.4 * t) ** 2
    q[:, 4] += scale * 0.08 * (1 - np.cos(2 * np.pi * 0.35 * t))
    q[:, 5] += scale * 0.06 * np.sin(2 * np.pi * 0.2 * t) ** 2
    return q


def test_run_equals_stepping(geom):
    q = sine_command(geom, 400, scale=2.5)  # beyond the knee: the limiter acts
    fresh = np.ones(400, bool)
    fresh[200:205] = False
    r = PlatformStage(geom, DT).run(q[:, :3], q[:, 3:], fresh)
    assert r.scale.min() < 1.0
    stage = PlatformStage(geom, DT)
    events = []
    for i in range(400):
        o = stage.step(q[i, :3], q[i, 3:], bool(fresh[i]))
        for name in (
            "commanded_length",
            "length",
            "velocity",
            "acceleration",
            "pose",
            "cab_specific_force",
            "cab_angular_velocity",
            "quat_xyzw",
            "legs_top_B",
            "limited_position",
            "limited_attitude",
        ):
            np.testing.assert_array_equal(getattr(o, name), getattr(r, name)[i])
        for name in ("scale", "fk_residual", "fk_iterations", "jacobian_condition", "parked"):
            assert getattr(o, name) == getattr(r, name)[i]
        events.extend((i, ev) for ev in o.events)
    assert events == r.events


def test_outputs_are_reused_buffers_with_the_documented_shapes(geom):
    stage = PlatformStage(geom, DT)
    q = geom.neutral_pose
    o1 = stage.step(q[:3], q[3:])
    arrays = {n: getattr(o1, n) for n in ("commanded_length", "pose", "legs_top_B")}
    o2 = stage.step(q[:3] + [0.01, 0, 0], q[3:])
    assert o1 is o2
    assert all(getattr(o2, n) is a for n, a in arrays.items())
    shapes = {
        "limited_position": (3,),
        "limited_attitude": (3,),
        "commanded_length": (6,),
        "length": (6,),
        "velocity": (6,),
        "acceleration": (6,),
        "pose": (6,),
        "quat_xyzw": (4,),
        "legs_top_B": (6, 3),
        "cab_specific_force": (3,),
        "cab_angular_velocity": (3,),
    }
    for name, shape in shapes.items():
        assert getattr(o2, name).shape == shape


def test_achieved_pose_quaternion_and_joints_agree(geom):
    q = sine_command(geom, 300)
    r = PlatformStage(geom, DT).run(q[:, :3], q[:, 3:])
    for i in range(0, 300, 37):
        pose = r.pose[i]
        R = euler_to_matrix(pose[3:])
        quat = Rotation.from_matrix(R).as_quat()  # (x, y, z, w)
        assert abs(np.dot(quat, r.quat_xyzw[i])) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(
            r.legs_top_B[i], pose[:3] + geom.platform_joints_m @ R.T, atol=1e-12
        )
        np.testing.assert_allclose(ik(geom, pose[:3], pose[3:]), r.length[i], atol=1e-9)


def test_inside_the_knee_the_cab_follows_the_command(geom):
    """Below the soft knee nothing limits: the achieved pose settles on the command."""
    disp = [0.05, -0.04, -0.03, math.radians(3), math.radians(4), math.radians(-5)]
    r = PlatformStage(geom, DT).run(*hold(geom, disp, 900))
    assert np.all(r.scale == 1.0)
    target = geom.neutral_pose + disp
    np.testing.assert_allclose(r.pose[-1], target, atol=1e-9)
    np.testing.assert_allclose(r.length[-1], ik(geom, target[:3], target[3:]), atol=1e-12)
    np.testing.assert_allclose(r.limited_position[-1], target[:3], atol=0)


def test_fk_iterations_stay_small_in_normal_motion(geom):
    q = sine_command(geom, 600)
    r = PlatformStage(geom, DT).run(q[:, :3], q[:, 3:])
    assert r.fk_iterations.max() <= 2 and r.fk_converged.all()
    assert np.all(r.jacobian_condition < 10.0)


def test_limiter_reports_one_start_and_one_end(geom):
    n = 1200
    q = sine_command(geom, n, scale=3.0)
    q[600:] = geom.neutral_pose  # then back home (through the guard)
    r = PlatformStage(geom, DT).run(q[:, :3], q[:, 3:])
    mine = [(i, ev.detail) for i, ev in r.events if ev.kind == "limiter_scale"]
    assert 2 <= len(mine) <= 4 and len(mine) % 2 == 0
    assert mine[0][1].startswith("started") and mine[-1][1].startswith("ended")
    for _, ev in r.events:
        assert isinstance(ev, Event) and ev.kind in EVENT_KINDS
        kind, detail = ev  # unpacks as the recorder expects
        assert isinstance(detail, str) and detail


def test_fk_failure_parks_and_reports_no_pose(geom):
    stage = PlatformStage(geom, DT, fk_max_iterations=0)  # a solver that cannot move
    q = np.tile(geom.neutral_pose + [0.05, 0, 0, 0, 0, 0], (100, 1))
    kinds = []
    for i in range(3):
        o = stage.step(q[i, :3], q[i, 3:])
        kinds += [ev.kind for ev in o.events]  # the output object is reused: collect now
    assert o.parked and not o.fk_converged
    assert [k for k in kinds if not k.startswith("guard")] == ["fault_fk", "park"]
    r = PlatformStage(geom, DT, fk_max_iterations=0).run(q[:, :3], q[:, 3:])
    bad = ~r.fk_converged
    assert bad.any()
    assert np.all(np.isnan(r.pose[bad])) and np.all(np.isnan(r.cab_specific_force[bad]))
    assert r.parked[np.argmax(bad) :].all()


# -- the layouts, the kernel arrays and the event records --------------------------------


def test_outputs_are_the_named_fields_of_one_buffer(geom):
    stage = PlatformStage(geom, DT)
    q = sine_command(geom, 50, scale=2.5)
    for i in range(50):
        o = stage.step(q[i, :3], q[i, 3:])
    assert o.flat is stage.out_flat
    # the stage's arrays are its one buffer's fields, by name (what stage_step reads)
    named = STAGE.view(stage.buffer)
    for name, a in (("par", stage.par), ("st", stage.st), ("out", stage.out_flat),
                    ("events", stage.event_queue), ("guard", stage.guard.memory),
                    ("servo", stage.servo.memory), ("park", stage.park.memory),
                    ("cues", stage.cues.memory), ("limiter", stage.limiter.memory)):  # fmt: skip
        assert np.shares_memory(a, stage.buffer)
        np.testing.assert_array_equal(a, STAGE.part(stage.buffer, name))
    np.testing.assert_array_equal(named["out"]["length"], o.length)
    rec = STAGE.record(stage.buffer)[0]
    assert rec.out.scale == o.scale and rec.st.step == stage.step_count
    np.testing.assert_array_equal(rec.st.history[0], o.pose)  # the newest achieved pose
    fields = OUTPUT.view(stage.out_flat)
    for name in OUTPUT.names:
        value = getattr(o, name)
        if OUTPUT.shape(name):
            assert value.shape == OUTPUT.shape(name) and np.shares_memory(value, o.flat)
            np.testing.assert_array_equal(value, fields[name])
        else:
            assert value == fields[name]
    assert np.shares_memory(o.pose, o.flat)
    np.testing.assert_array_equal(o.pose, np.concatenate([o.position, o.attitude]))
    assert isinstance(o.fk_iterations, int) and isinstance(o.parked, bool)


def test_the_arrays_kernels_see_cannot_be_rebound(geom):
    """A rebound array would leave a compiled caller writing the old one: it raises."""
    stage = PlatformStage(geom, DT)
    owners = {
        stage: ("par", "st", "event_queue", "out", "out_flat", "buffer"),
        stage.limiter: ("par", "st", "record"),
        stage.guard: ("par", "st", "record"),
        stage.servo: ("par", "st", "record"),
        stage.park: ("par", "st", "record"),
        stage.cues: ("par", "st", "record"),
        stage.limiter.k: ("par", "ws", "record"),
        stage.out: ("length", "pose", "scale"),
    }
    for obj, names in owners.items():
        for name in names:
            with pytest.raises(AttributeError):
                setattr(obj, name, np.zeros(6))


def stepped_events(geom, q):
    """``(step index, Event)`` of ``PlatformStage.step`` over the commands ``q`` (n, 6)."""
    stage, events = PlatformStage(geom, DT), []
    for i in range(q.shape[0]):
        events += [(i, ev) for ev in stage.step(q[i, :3], q[i, 3:]).events]
    return stage, events


def test_stage_step_leaves_records_that_take_events_words_as_step_does(geom):
    q = sine_command(geom, 400, scale=3.0)
    q[300, 4] = math.nan  # and a fault, with its park
    ref, expected = stepped_events(geom, q)
    assert {"limiter_scale", "fault_nonfinite", "park"} <= {ev.kind for _, ev in expected}
    stage = PlatformStage(geom, DT)
    cmd = np.empty(6)
    pending = []
    for i in range(400):
        cmd[:] = q[i]
        pending.append(stage_step(stage.buffer, cmd, True))
    assert pending[-1] == len(expected) and pending == sorted(pending)  # nothing taken yet
    assert stage.step_count == 400
    assert stage.take_events() == expected
    assert stage.take_events() == [] and EVENT_QUEUE.view(stage.event_queue)["pending"] == 0
    np.testing.assert_array_equal(stage.out_flat, ref.out_flat)


def test_a_full_event_queue_loses_records_loudly():
    q = EVENT_QUEUE.zeros()
    rec = EVENT_QUEUE.record(q)[0]
    offsets = [event_push(rec, float(i), 0.0, 1.0) for i in range(EVENT_CAPACITY + 2)]
    assert offsets[EVENT_CAPACITY - 1] >= 0 and offsets[EVENT_CAPACITY:] == [-1, -1]
    assert EVENT_QUEUE.view(q)["pending"] == EVENT_CAPACITY
    with pytest.raises(RuntimeError, match="2 event records lost"):
        take_records(q)
    assert not q.any()  # emptied: the next block starts clean
