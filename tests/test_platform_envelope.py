"""Single-DOF envelope of the default platform against the Moog 6DOF2000E; the IK report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from washout_sim.infra.config_error import ConfigError
from washout_sim.platform import (
    DOFS,
    MOOG_6DOF2000E,
    envelope,
    format_envelope,
    format_ik,
    ik,
    ik_report,
    load_platform,
    pose_jacobian,
)


@pytest.fixture(scope="module")
def geom():
    return load_platform("default")


@pytest.fixture(scope="module")
def env(geom):
    return envelope(geom)


def test_reference_table_is_the_published_one():
    # REFERENCE.md, Moog 6DOF2000E: roll +-21, pitch +-22, yaw +-22 deg; heave +-0.178 m;
    # surge +0.259 / -0.241 m; sway +-0.259 m.
    d = math.radians
    expected = {
        "roll": (-d(21), d(21)),
        "pitch": (-d(22), d(22)),
        "yaw": (-d(22), d(22)),
        "heave": (-0.178, 0.178),
        "surge": (-0.241, 0.259),
        "sway": (-0.259, 0.259),
    }
    assert set(MOOG_6DOF2000E) == set(expected)
    for dof, (neg, pos) in expected.items():
        assert MOOG_6DOF2000E[dof] == (pytest.approx(neg), pytest.approx(pos))


@pytest.mark.parametrize("dof", DOFS)
def test_default_envelope_matches_moog_within_15_percent_each_way(env, dof):
    neg, pos = env[dof]
    ref_neg, ref_pos = MOOG_6DOF2000E[dof]
    assert neg < 0 < pos
    assert neg / ref_neg == pytest.approx(1.0, abs=0.15)
    assert pos / ref_pos == pytest.approx(1.0, abs=0.15)


@pytest.mark.parametrize("dof", DOFS)
def test_envelope_edge_is_where_a_leg_reaches_its_limit(geom, env, dof):
    d = DOFS.index(dof)
    for edge in env[dof]:
        for f, inside in ((1.0 - 1e-6, True), (1.0 + 1e-6, False)):
            q = geom.neutral_pose.copy()
            q[d] += f * edge
            L = ik(geom, q[:3], q[3:])
            ok = bool(geom.min_length_m <= L.min() and L.max() <= geom.max_length_m)
            assert ok is inside
        q = geom.neutral_pose.copy()
        q[d] += edge
        L = ik(geom, q[:3], q[3:])
        gap = min(abs(L.min() - geom.min_length_m), abs(L.max() - geom.max_length_m))
        assert gap < 1e-6


def test_envelope_with_margin_is_smaller(geom, env):
    env_m = envelope(geom, margin_m=geom.guard_margin_m)
    for dof in DOFS:
        assert env[dof][0] < env_m[dof][0] < 0 < env_m[dof][1] < env[dof][1]


def test_leg_limits_cover_the_moog_rates_at_neutral(geom):
    """The table's single-DOF velocities and accelerations need leg rates within the limits."""
    d, G = math.radians, 9.80665
    vel = [0.5, 0.5, 0.3, d(30), d(30), d(40)]  # REFERENCE.md, Moog 6DOF2000E
    acc = [0.6 * G, 0.6 * G, 0.7 * G, d(500), d(500), d(400)]
    J = pose_jacobian(geom, geom.neutral_pose)
    for j in range(6):
        assert np.max(np.abs(J[:, j])) * vel[j] <= geom.max_velocity_mps
        assert np.max(np.abs(J[:, j])) * acc[j] <= geom.max_acceleration_mps2


def test_format_envelope_lists_every_dof_and_the_ratios(geom, env):
    text = format_envelope(geom)
    for dof in DOFS:
        assert dof in text
    assert "Moog 6DOF2000E" in text and "heave (z, + down)" in text
    ratio = env["surge"][1] / MOOG_6DOF2000E["surge"][1]
    assert f"{ratio:.3f}" in text
    alone = format_envelope(geom, reference=None)
    assert "Moog" not in alone and "ratio" not in alone


def test_ik_report_signs_and_units(geom):
    L0 = geom.neutral_lengths_m
    # heave +0.05 m is DOWN in {B}: every leg shortens
    r = ik_report(geom, [0, 0, 0.05, 0, 0, 0])
    assert all(x < 0 for x in r["delta_m"])
    assert r["p_BP_B_m"] == pytest.approx([0, 0, -geom.neutral_height_m + 0.05])
    # pitch in degrees
    r = ik_report(geom, [0, 0, 0, 0, 5.0, 0])
    assert r["attitude_rad"] == pytest.approx([0, math.radians(5.0), 0])
    np.testing.assert_allclose(r["lengths_m"], ik(geom, r["p_BP_B_m"], r["attitude_rad"]))
    assert r["within_limits"] and r["legs_out_of_range"] == []
    np.testing.assert_allclose(r["neutral_lengths_m"], L0)
    json.dumps(r)
    # far outside: legs named 1-6
    r = ik_report(geom, [0, 0, -0.5, 0, 0, 0])
    assert not r["within_limits"] and r["legs_out_of_range"] == [1, 2, 3, 4, 5, 6]
    assert all(u > 1 for u in r["stroke_use"])


def test_format_ik_and_bad_pose(geom):
    text = format_ik(geom, [0.1, 0, 0, 0, 0, 0])
    assert "within the stroke limits" in text and "surge +0.1000 m" in text
    assert "OUT" in format_ik(geom, [0.5, 0, 0, 0, 0, 0])
    with pytest.raises(ConfigError) as exc:
        ik_report(geom, [0, 0, math.nan, 0, 0, 0])
    assert exc.value.key == "--pose"
    with pytest.raises(ConfigError):
        ik_report(geom, [0, 0, 0])


def test_sensible_leg_changes_for_each_dof(geom):
    """Signs, from the geometry rather than hard-coded: which legs lengthen for each DOF."""
    q0 = geom.neutral_pose
    L0 = geom.neutral_lengths_m
    u = (geom.platform_joints_m + geom.neutral_p_BP_B - geom.base_joints_m) / L0[:, None]
    P = geom.platform_joints_m

    def dl(d, v):
        q = q0.copy()
        q[d] += v
        return ik(geom, q[:3], q[3:]) - L0

    # surge forward: legs leaning forward (platform joint ahead of its base joint) lengthen
    lean = u[:, 0]
    sel = np.abs(lean) > 0.05
    assert np.all(np.sign(dl(0, 0.02)[sel]) == np.sign(lean[sel]))
    # heave up (negative z) lengthens every leg
    assert np.all(dl(2, -0.02) > 0)
    # pitch nose up: the front of the platform rises, its legs lengthen; the back shortens
    d = dl(4, math.radians(3))
    assert np.all(d[P[:, 0] > 0.1] > 0) and np.all(d[P[:, 0] < -0.1] < 0)
    # roll right: the right side (y > 0) goes down, its legs shorten
    d = dl(3, math.radians(3))
    assert np.all(d[P[:, 1] > 0.1] < 0) and np.all(d[P[:, 1] < -0.1] > 0)
    # yaw: the two legs of each base pair change in opposite directions, equally
    d = dl(5, math.radians(3))
    np.testing.assert_allclose(d[0::2], -d[1::2], rtol=0.05)
    assert np.all(np.abs(d) > 1e-3)
