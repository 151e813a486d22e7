"""The bodies: one entry per robot, asked wherever "which robot" matters."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest

import robopain.bodies as bodies
from robopain.bodies import BODIES, ArmBody, Body, DodgeBallBody, body_from_metadata, make_body


@pytest.mark.parametrize("name", sorted(BODIES))
def test_every_body_has_the_protocol_and_its_state_labels_match_its_env(name):
    body = BODIES[name]()
    assert isinstance(body, Body) and body.name == name
    env = body.make_env()
    observation, _ = env.reset(seed=0)
    assert observation["state"].shape == (len(body.state_labels),)
    assert set(body.evaluation_policies) <= set(body.policy_names)
    env.close()


@pytest.mark.parametrize(
    "body", [DodgeBallBody(wheel_encoders=False), ArmBody(num_arms=2, link_lengths=(0.3, 0.3, 0.1))]
)
def test_a_body_is_rebuilt_from_a_detectors_metadata_read_back_from_json(body):
    metadata = json.loads(json.dumps({"body": body.name, "env": asdict(body)}))
    assert body_from_metadata(metadata) == body


def test_a_detector_saved_without_a_body_is_dodge_balls_and_an_unknown_body_is_named():
    assert body_from_metadata({}) == DodgeBallBody()
    with pytest.raises(ValueError, match=r"unknown body 'hexapod'; the bodies are dodgeball, rotating_bar"):
        make_body("hexapod")


@pytest.mark.parametrize(
    "values, named",
    [({"num_arms": 3}, "num_arms"), ({"joint_noise": -0.1}, "joint_noise"), ({"link_lengths": (0.3, 0.0, 0.1)},
     "link_lengths"), ({"control_period": 0.0123}, "control_period"), ({"evaluation_task": "none"}, "evaluation_task"),
     ({"bar_angular_velocity": float("nan")}, "bar_angular_velocity")],
)  # fmt: skip
def test_a_bad_arm_value_is_named_without_building_an_env(monkeypatch, values, named):
    def no_env(*args, **kwargs):
        raise AssertionError("the body built an env to check its values")

    monkeypatch.setattr(bodies, "RotatingBarEnv", no_env)
    with pytest.raises(ValueError, match=named):
        ArmBody(**values)
    ArmBody()  # the defaults pass, still without an env
