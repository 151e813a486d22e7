"""MuJoCo benchmarks with the Gymnasium API.

Importing this package configures headless rendering (see :mod:`robopain.sim.gl`)
before it imports MuJoCo, and registers the environments:

* ``robopain/DodgeBall-v0``: Dodge Ball with one ball;
* ``robopain/DodgeBall8-v0``: Dodge Ball with eight balls (thesis chapter 5);
* ``robopain/DodgeBall8Tracking-v0``: eight balls launched 0.6 s apart, each aimed
  at the robot's position when it launches (the refined task of :mod:`robopain.rl.tasks`);
* ``robopain/DodgeBallIMU-v0``, ``robopain/DodgeBall8IMU-v0``, ``robopain/DodgeBall8TrackingIMU-v0``:
  the same tasks with the body's physics-rate proprioception, the observation's ``imu`` key
  (``imu=True``: an accelerometer, a gyroscope and both wheel motors' torques, every 5 ms
  sub-step, :mod:`robopain.sim.imu`). They are variants, not new versions: the ids above
  keep their spaces and stay current (Gymnasium would call an id with a newer version out
  of date);
* ``robopain/RotatingBar-v0``: one arm reaching a fixed target while a bar sweeps
  through it (thesis 1.5); ``robopain/RotatingBarSequence-v0``: three targets in a
  row; ``robopain/RotatingBarMoving-v0``: a moving target;
  ``robopain/RotatingBarTwoArms-v0``: two arms, fixed targets.
"""

from robopain.sim.gl import RenderingUnavailableError, configure_headless_gl, missing_gl_message

configure_headless_gl()
try:  # MuJoCo loads its OpenGL backend here: a missing library fails with an unrelated-looking error
    import mujoco  # noqa: E402,F401
except ImportError:
    raise
except Exception as error:  # noqa: BLE001 - PyOpenGL raises AttributeError, OSError, ...
    raise RenderingUnavailableError(missing_gl_message(error)) from error

import gymnasium  # noqa: E402

from robopain.sim.dodgeball import DodgeBallEnv  # noqa: E402
from robopain.sim.launch import TRACKING_LAUNCH, BallLaunch  # noqa: E402
from robopain.sim.rotating_bar import RotatingBarEnv  # noqa: E402

DODGEBALL_IDS: dict[str, dict] = {
    "robopain/DodgeBall-v0": {"num_balls": 1},
    "robopain/DodgeBall8-v0": {"num_balls": 8},
    "robopain/DodgeBall8Tracking-v0": {"num_balls": 8, "launch": TRACKING_LAUNCH},
    "robopain/DodgeBallIMU-v0": {"num_balls": 1, "imu": True},
    "robopain/DodgeBall8IMU-v0": {"num_balls": 8, "imu": True},
    "robopain/DodgeBall8TrackingIMU-v0": {"num_balls": 8, "launch": TRACKING_LAUNCH, "imu": True},
}

ROTATING_BAR_IDS: dict[str, dict] = {
    "robopain/RotatingBar-v0": {"task": "fixed"},
    "robopain/RotatingBarSequence-v0": {"task": "sequence"},
    "robopain/RotatingBarMoving-v0": {"task": "moving"},
    "robopain/RotatingBarTwoArms-v0": {"num_arms": 2, "task": "fixed"},
}
ENTRY_POINTS = {
    **dict.fromkeys(DODGEBALL_IDS, "robopain.sim.dodgeball:DodgeBallEnv"),
    **dict.fromkeys(ROTATING_BAR_IDS, "robopain.sim.rotating_bar:RotatingBarEnv"),
}


def _register() -> None:
    for env_id, kwargs in (DODGEBALL_IDS | ROTATING_BAR_IDS).items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=ENTRY_POINTS[env_id], kwargs=kwargs)


_register()

__all__ = ["BallLaunch", "DodgeBallEnv", "DODGEBALL_IDS", "RotatingBarEnv", "ROTATING_BAR_IDS"]
