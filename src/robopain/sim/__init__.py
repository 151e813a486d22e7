"""MuJoCo benchmarks with the Gymnasium API.

Importing this package configures headless rendering (see :mod:`robopain.sim.render`)
before MuJoCo creates any OpenGL context, and registers the environments:

* ``robopain/DodgeBall-v0``: Dodge Ball with one ball;
* ``robopain/DodgeBall8-v0``: Dodge Ball with eight balls (thesis chapter 5).
"""

from robopain.sim.render import configure_headless_gl, import_mujoco

configure_headless_gl()
import_mujoco()

import gymnasium  # noqa: E402

from robopain.sim.dodgeball import DodgeBallEnv  # noqa: E402
from robopain.sim.launch import BallLaunch  # noqa: E402

DODGEBALL_IDS: dict[str, int] = {"robopain/DodgeBall-v0": 1, "robopain/DodgeBall8-v0": 8}


def _register() -> None:
    for env_id, num_balls in DODGEBALL_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="robopain.sim.dodgeball:DodgeBallEnv",
                kwargs={"num_balls": num_balls},
            )


_register()

__all__ = ["BallLaunch", "DodgeBallEnv", "DODGEBALL_IDS"]
