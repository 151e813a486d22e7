"""Property-based tests: every env argument, action and ``--set`` override is either accepted
and runs, or refused with a ValueError that names it; never another exception, never a NaN."""

from __future__ import annotations

import dataclasses
import os
import typing

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robopain.config import ConfigError
from robopain.sim import DodgeBallEnv, RotatingBarEnv
from robopain.study.run import RUN_PROFILES, RunConfig


def examples(default: int) -> int:
    """Examples per property: ``default``, or ``ROBOPAIN_EXAMPLES`` (``benchmarks/reliability.py`` sets it)."""
    return int(os.environ.get("ROBOPAIN_EXAMPLES", default))


PROPERTY = settings(max_examples=examples(30), deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: numbers a hostile or careless user might pass for a physical quantity
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10.0, max_value=10.0),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 0.0, -0.0, 1e-12, 1e12, 5e-3, 0.025]),
)
DODGEBALL_NUMBERS = (
    "control_period", "physics_timestep", "max_wheel_speed", "wheel_speed_noise", "floor_friction",
    "lane_half_width", "start_x_spread", "time_limit", "pass_distance", "rest_speed",
)  # fmt: skip
BAR_NUMBERS = (
    "bar_angular_velocity", "bar_angular_acceleration", "bar_max_angular_velocity", "bar_length", "bar_width",
    "bar_thickness", "bar_height", "base_height", "arm_spacing", "joint_noise", "initial_noise",
    "target_orbit_radius", "target_orbit_speed", "success_radius", "hold_time", "distance_weight",
    "success_bonus", "control_period", "physics_timestep", "time_limit",
)  # fmt: skip


def run_a_few_steps(env, actions: int = 4) -> None:
    """Reset and step ``env``; every observation must be finite."""
    try:
        observation, _ = env.reset(seed=0)
        for _ in range(actions):
            observation, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.isfinite(reward)
            for value in observation.values():
                assert np.isfinite(value).all(), observation
            if terminated or truncated:
                break
    finally:
        env.close()


def accepted_or_named(make, arguments: dict) -> None:
    """``make(**arguments)`` runs, or raises a ValueError naming one of the arguments."""
    try:
        env = make(**arguments)
    except ValueError as error:
        assert any(name in str(error) for name in arguments), (arguments, error)
        return
    run_a_few_steps(env)


@PROPERTY
@given(st.dictionaries(st.sampled_from(DODGEBALL_NUMBERS), NUMBERS, min_size=1, max_size=3),
       st.integers(min_value=-3, max_value=9))  # fmt: skip
def test_dodgeball_arguments_are_accepted_or_refused_by_name(arguments, balls):
    accepted_or_named(lambda **kw: DodgeBallEnv(camera_observation=False, **kw), {**arguments, "num_balls": balls})


@PROPERTY
@given(st.dictionaries(st.sampled_from(BAR_NUMBERS), NUMBERS, min_size=1, max_size=3))
def test_rotating_bar_arguments_are_accepted_or_refused_by_name(arguments):
    accepted_or_named(lambda **kw: RotatingBarEnv(camera_observation=False, **kw), arguments)


ACTIONS = st.one_of(
    st.integers(min_value=-(2**64), max_value=2**64),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=3),
    st.none(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6).map(np.array),
    st.lists(st.integers(-5, 5), max_size=6).map(lambda v: np.array(v, dtype=np.int64)),
)


@pytest.fixture(scope="module")
def envs():
    made = {"dodgeball": DodgeBallEnv(1, camera_observation=False), "bar": RotatingBarEnv(camera_observation=False)}
    yield made
    for env in made.values():
        env.close()


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["dodgeball", "bar"]), ACTIONS)
def test_an_action_steps_or_is_refused_as_an_invalid_action(envs, which, action):
    env = envs[which]
    env.reset(seed=0)
    try:
        observation, reward, *_ = env.step(action)
    except ValueError as error:
        assert "action" in str(error)
        return
    if which == "dodgeball":  # one of the five actions
        assert env.action_space.contains(action) or (type(action) is int and 0 <= action < 5)
    else:  # joint targets, clipped to [-1, 1] as Gymnasium's MuJoCo envs do
        assert np.shape(action) == env.action_space.shape and np.isfinite(action).all()
    assert np.isfinite(reward) and all(np.isfinite(v).all() for v in observation.values())


def dotted_keys(cls: type, prefix: str = "") -> list[str]:
    """Every dotted key of config class ``cls`` (nested dataclasses expanded)."""
    keys = []
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        if dataclasses.is_dataclass(hint):
            keys += dotted_keys(hint, f"{prefix}{field.name}.")
        else:
            keys.append(prefix + field.name)
    return keys


RUN_KEYS = dotted_keys(RunConfig)
VALUES = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "-1", "0", "1e308", "1e999", "true", "'x'", "[]", "[1, 2]", "{a = 1}",
                     "[/x]", "..", "'../../outside.gif'", '"a\\u0000b"', "", "=", "[[1]]", "2**64"]),
    st.integers(min_value=-(2**65), max_value=2**65).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=8),
)  # fmt: skip
KEYS = st.one_of(st.sampled_from(RUN_KEYS), st.text(max_size=12), st.sampled_from(RUN_KEYS).map(lambda k: k + ".x"))


@settings(max_examples=examples(400), deadline=None)
@given(KEYS, VALUES)
def test_a_set_override_is_accepted_or_refused_naming_its_key(key, value):
    try:
        config = RUN_PROFILES.load(None, None, [f"{key}={value}"])
    except ConfigError as error:
        named = f"{key}={value}".partition("=")[0].strip().split(".")[0]  # the key as the parser splits it
        message = str(error)
        assert repr(named)[1:-1] in message or "override" in message, (key, value, error)
        return
    assert isinstance(config, RunConfig)
    env = config.detect.collect.env
    if key.startswith("detect.collect.env."):  # accepted body settings must make a body that runs
        run_a_few_steps(DodgeBallEnv(**{**env.env_arguments(), "camera_observation": False}))
