"""The MuJoCo scenes of the benchmarks, as XML files beside this module."""

from importlib import resources

import mujoco


def load_spec(name: str, physics_timestep: float, offscreen_width: int, offscreen_height: int) -> mujoco.MjSpec:
    """The ``mujoco.MjSpec`` of scene ``name`` (an XML file here) with its time step (s) and
    offscreen buffer (pixels) set (the buffer no larger than the largest image rendered: fast on llvmpipe)."""
    spec = mujoco.MjSpec.from_string(resources.files(__name__).joinpath(name).read_text())
    spec.option.timestep = physics_timestep
    spec.visual.global_.offwidth = offscreen_width
    spec.visual.global_.offheight = offscreen_height
    return spec
