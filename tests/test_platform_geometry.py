"""Platform geometry files: presets, both joint forms, validation errors that name the key."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from washout_sim.infra.config_error import ConfigError
from washout_sim.platform import (
    PlatformGeometry,
    hexapod_joints,
    load_platform,
    platform_from_dict,
    platform_from_toml,
    platform_to_dict,
    preset_names,
)
from washout_sim.platform.presets import DEFAULT_TOML


@pytest.fixture(scope="module")
def default():
    return load_platform("default")


def test_presets_load_and_are_named():
    assert "default" in preset_names()
    for name in preset_names():
        g = load_platform(name)
        assert g.name == name
        assert g.base_joints_m.shape == (6, 3) and g.platform_joints_m.shape == (6, 3)


def test_neutral_is_above_the_base_with_equal_legs_inside_the_stroke(default):
    g = default
    np.testing.assert_array_equal(g.neutral_pose, [0, 0, -g.neutral_height_m, 0, 0, 0])
    L0 = g.neutral_lengths_m
    np.testing.assert_allclose(L0, L0[0], rtol=1e-12)  # three-fold symmetric hexapod
    lo, hi = g.usable_stroke_m
    assert lo < L0.min() and L0.max() < hi
    # platform joints above the base joints at neutral (z down): legs point up
    top_z = g.platform_joints_m[:, 2] - g.neutral_height_m
    assert np.all(top_z < g.base_joints_m[:, 2])
    assert g.pilot_head_m[2] < 0.0  # the head is above the platform origin


def test_arrays_are_read_only(default):
    with pytest.raises(ValueError):
        default.base_joints_m[0, 0] = 1.0
    with pytest.raises(AttributeError):
        default.neutral_height_m = 2.0  # frozen


def test_to_dict_round_trip_gives_an_equal_geometry(default):
    d = platform_to_dict(default)
    again = platform_from_dict(d)
    assert again == default
    assert platform_to_dict(again) == d
    for key in ("min_length_m", "max_length_m", "max_velocity_mps", "max_acceleration_mps2"):
        assert d[key] == getattr(default, key)
    import json

    json.dumps(d)  # plain values only


def test_parametric_form_is_the_explicit_form(default):
    text = DEFAULT_TOML
    base, plat = hexapod_joints(1.034, 0.553, 15.45, 3.65, 180.0, 0.083)
    np.testing.assert_allclose(default.base_joints_m, base, atol=1e-15)
    np.testing.assert_allclose(default.platform_joints_m, plat, atol=1e-15)
    assert "base_radius_m" in text


def test_hexapod_layout_convention():
    base, plat = hexapod_joints(1.0, 0.5, 10.0, 5.0, 0.0, 0.0)
    az_b = np.degrees(np.arctan2(base[:, 1], base[:, 0]))
    az_p = np.degrees(np.arctan2(plat[:, 1], plat[:, 0]))
    np.testing.assert_allclose(az_b, [-10, 10, 110, 130, -130, -110], atol=1e-12)
    np.testing.assert_allclose(az_p, [-55, 55, 65, 175, -175, -65], atol=1e-12)
    np.testing.assert_allclose(np.hypot(base[:, 0], base[:, 1]), 1.0)
    np.testing.assert_allclose(np.hypot(plat[:, 0], plat[:, 1]), 0.5)
    # azimuth 0: mirror-symmetric about the x-z plane (y -> -y maps the set onto itself)
    mirrored = base * [1, -1, 1]
    assert all(np.min(np.linalg.norm(base - m, axis=1)) < 1e-12 for m in mirrored)


def test_stroke_form(tmp_path):
    text = DEFAULT_TOML.replace("min_length_m = 1.005", "stroke_m = 0.3").replace(
        "max_length_m = 1.291\n", ""
    )
    g = platform_from_toml(text)
    L0 = g.neutral_lengths_m[0]
    assert g.min_length_m == pytest.approx(L0 - 0.15) and g.max_length_m == pytest.approx(L0 + 0.15)


def test_file_loading_and_name_from_stem(tmp_path, default):
    p = tmp_path / "mine.toml"
    p.write_text(DEFAULT_TOML.replace('name = "default"\n', ""))
    g = load_platform(str(p))
    assert g.name == "mine"
    assert platform_to_dict(g)["base_joints_m"] == platform_to_dict(default)["base_joints_m"]
    assert load_platform(p) == g  # a Path works too


def test_unknown_preset_and_missing_file():
    with pytest.raises(ConfigError, match="unknown platform preset 'nope'.*default"):
        load_platform("nope")
    with pytest.raises(ConfigError, match="not found"):
        load_platform("/no/such/platform.toml")


def _line_of(text: str, key: str) -> int:
    return next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith(key))


@pytest.mark.parametrize(
    ("key", "old", "new", "reason"),
    [
        ("base_radius_m", "base_radius_m = 1.034", "base_radius_m = -1.0", "must be >"),
        ("base_radius_m", "base_radius_m = 1.034", 'base_radius_m = "big"', "must be a number"),
        ("neutral_height_m", "neutral_height_m = 0.963", "neutral_height_m = true", "number"),
        ("max_length_m", "neutral_height_m = 0.963", "neutral_height_m = 2.0", "neutral leg"),
        ("min_length_m", "min_length_m = 1.005", "min_length_m = 1.2", "neutral leg"),
        ("max_length_m", "max_length_m = 1.291", "max_length_m = 1.0", "must be > min"),
        ("max_velocity_mps", "max_velocity_mps = 0.6", "max_velocity_mps = 0", "must be in (0"),
        (
            "max_acceleration_mps2",
            "max_acceleration_mps2 = 9.0",
            "max_acceleration_mps2 = nan",
            "finite",
        ),
        (
            "pilot_head_m",
            "pilot_head_m = [0.0, 0.0, -1.0]",
            "pilot_head_m = [0.0, -1.0]",
            "array of",
        ),
        (
            "pilot_head_m",
            "pilot_head_m = [0.0, 0.0, -1.0]",
            "pilot_head_m = [0.0, true, -1.0]",
            "no booleans",
        ),
        ("servo_zeta", "servo_zeta = 1.0", "servo_zeta = 0.0", "must be in [1, 10]"),
        ("servo_zeta", "servo_zeta = 1.0", "servo_zeta = 0.99", "underdamped"),
        ("servo_zeta", "servo_zeta = 1.0", "servo_zeta = 10.5", "must be in [1, 10]"),
        (
            "servo_omega_rad_s",
            "servo_omega_rad_s = 25.132741228718345",
            "servo_omega_rad_s = 60.01",
            "must be in [1, 60] rad/s",
        ),
        (
            "servo_omega_rad_s",
            "servo_omega_rad_s = 25.132741228718345",
            "servo_omega_rad_s = 0.5",
            "must be in [1, 60] rad/s",
        ),
        ("servo_delay_s", "servo_delay_s = 0.0", "servo_delay_s = -0.1", "must be in [0"),
        ("guard_margin_m", "guard_margin_m = 0.01", "guard_margin_m = 0.2", "quarter"),
        ("limiter_knee", "limiter_knee = 0.8", "limiter_knee = 1.0", "(0, 1)"),
        ("stale_timeout_s", "stale_timeout_s = 0.1", "stale_timeout_s = 0", "must be in (0"),
        ("park_velocity_mps", "park_velocity_mps = 0.15", "park_velocity_mps = 1.0", "0.6"),
        (
            "park_acceleration_mps2",
            "park_acceleration_mps2 = 1.0",
            "park_acceleration_mps2 = 10.0",
            "must be in (0, 9]",
        ),
        (
            "base_half_angle_deg",
            "base_half_angle_deg = 15.45",
            "base_half_angle_deg = 90",
            "must be in",
        ),
        ("name", 'name = "default"', "name = 3", "must be a string"),
    ],
)
def test_bad_values_name_the_key_and_line(tmp_path, key, old, new, reason):
    assert old in DEFAULT_TOML
    text = DEFAULT_TOML.replace(old, new)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_platform(p)
    e = exc.value
    assert e.key == key
    assert reason in e.reason
    assert e.file == str(p)
    assert e.line == _line_of(text, key)
    assert str(e).startswith(f"{p}:{e.line}: {key}: ")


@pytest.mark.parametrize("misspelt", ["base_radius", "max_velocity", "servo_omega", "margin_m"])
def test_unknown_keys_are_rejected_with_a_suggestion(misspelt):
    text = DEFAULT_TOML + f"{misspelt} = 1.0\n"
    with pytest.raises(ConfigError) as exc:
        platform_from_toml(text, file="x.toml")
    assert exc.value.key == misspelt
    assert "unknown key" in exc.value.reason
    assert exc.value.line == len(text.splitlines())


def test_both_joint_forms_at_once_is_an_error(default):
    text = DEFAULT_TOML + f"base_joints_m = {default.base_joints_m.tolist()}\n"
    with pytest.raises(ConfigError, match="either") as exc:
        platform_from_toml(text)
    assert exc.value.key in ("base_radius_m", "platform_radius_m")


def test_explicit_form_needs_both_joint_sets_of_six(default):
    d = platform_to_dict(default)
    del d["platform_joints_m"]
    with pytest.raises(ConfigError) as exc:
        platform_from_dict(d)
    assert exc.value.key == "platform_joints_m"
    d = platform_to_dict(default)
    d["base_joints_m"] = d["base_joints_m"][:5]
    with pytest.raises(ConfigError) as exc:
        platform_from_dict(d)
    assert exc.value.key == "base_joints_m"


def test_stroke_needs_equal_legs_and_excludes_min_max(default):
    d = platform_to_dict(default)
    d["stroke_m"] = 0.3
    with pytest.raises(ConfigError) as exc:
        platform_from_dict(d)
    assert exc.value.key == "stroke_m"
    d = platform_to_dict(default)
    del d["min_length_m"], d["max_length_m"]
    d["stroke_m"] = 0.3
    d["base_joints_m"][0][0] += 0.05  # unequal neutral legs
    with pytest.raises(ConfigError, match="equal") as exc:
        platform_from_dict(d)


def test_singular_joints_are_rejected(default):
    # each platform joint straight inward of its base joint: every leg lies in a radial
    # plane, so a yaw moves no leg (singular Jacobian); the legs are still inside the stroke
    d = platform_to_dict(default)
    d["platform_joints_m"] = (default.base_joints_m * 0.535).tolist()
    with pytest.raises(ConfigError, match="singular") as exc:
        platform_from_dict(d)
    assert exc.value.key == "platform_joints_m"


def _joints(base: np.ndarray, plat: np.ndarray, h: float) -> SimpleNamespace:
    """Joints and neutral height alone, unvalidated: all that both condition numbers read."""
    return SimpleNamespace(
        base_joints_m=np.asarray(base, dtype=float),
        platform_joints_m=np.asarray(plat, dtype=float),
        neutral_p_BP_B=np.array([0.0, 0.0, -h]),
        neutral_pose=np.array([0.0, 0.0, -h, 0.0, 0.0, 0.0]),
    )


@pytest.mark.parametrize("seed", range(40))
def test_the_validation_condition_is_the_kinematics_one(seed):
    """The numpy condition number the validation computes at neutral is the compiled
    kinematics' (one-sided Jacobi): hexapods of any proportions, joints moved at random,
    and a layout made singular (each platform joint straight inward of its base joint)."""
    from washout_sim.platform.geometry import _neutral_condition
    from washout_sim.platform.kinematics import jacobian_condition

    rng = np.random.default_rng(seed)
    base, plat = hexapod_joints(
        rng.uniform(0.5, 2.0), rng.uniform(0.2, 1.5), rng.uniform(0, 60), rng.uniform(0, 60),
        rng.uniform(-180, 180), rng.uniform(-0.2, 0.2),
    )  # fmt: skip
    if seed % 4 == 3:
        plat = base * rng.uniform(0.3, 0.8)
    elif seed % 2:
        plat = plat + rng.normal(scale=0.05, size=(6, 3))
    g = _joints(base, plat, rng.uniform(0.5, 2.0))
    ours, kernel = _neutral_condition(g), jacobian_condition(g, g.neutral_pose)
    if seed % 4 == 3:
        assert not ours < 1e6 and not kernel < 1e6
    else:
        assert ours == pytest.approx(kernel, rel=1e-9)


def test_constructor_validates_like_the_loader(default):
    kw = {k: v for k, v in platform_to_dict(default).items()}
    kw["max_velocity_mps"] = math.inf
    with pytest.raises(ConfigError) as exc:
        PlatformGeometry(**kw)
    assert exc.value.key == "max_velocity_mps"
