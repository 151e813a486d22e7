"""MuJoCo benchmarks with the Gymnasium API.

Importing this package configures headless rendering (see :mod:`robopain.sim.render`)
before MuJoCo creates any OpenGL context, and registers the environments:

* ``robopain/DodgeBall-v0``: Dodge Ball with one ball;
* ``robopain/DodgeBall8-v0``: Dodge Ball with eight balls (thesis chapter 5);
* ``robopain/DodgeBall8Tracking-v0``: eight balls launched 0.6 s apart, each aimed
  at the robot's position when it launches (the refined task of :mod:`robopain.rl.tasks`).
"""

from robopain.sim.render import configure_headless_gl, import_mujoco

configure_headless_gl()
import_mujoco()

import gymnasium  # noqa: E402

from robopain.sim.dodgeball import DodgeBallEnv  # noqa: E402
from robopain.sim.launch import TRACKING_LAUNCH, BallLaunch  # noqa: E402

DODGEBALL_IDS: dict[str, dict] = {
    "robopain/DodgeBall-v0": {"num_balls": 1},
    "robopain/DodgeBall8-v0": {"num_balls": 8},
    "robopain/DodgeBall8Tracking-v0": {"num_balls": 8, "launch": TRACKING_LAUNCH},
}


def _register() -> None:
    for env_id, kwargs in DODGEBALL_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="robopain.sim.dodgeball:DodgeBallEnv", kwargs=kwargs)


_register()

__all__ = ["BallLaunch", "DodgeBallEnv", "DODGEBALL_IDS"]
