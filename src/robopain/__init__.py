"""robopain: learned robotic pain - benchmarks, perturbation detection, anticipation, RL.

The package root is light: it loads neither MuJoCo nor OpenGL, so the recurrent cells
(:mod:`robopain.cells`) stay pure PyTorch. ``import robopain.sim`` sets up headless MuJoCo
rendering and registers the Gymnasium environments (``robopain/DodgeBall-v0``,
``robopain/DodgeBall8-v0``, ...); every module that simulates imports it.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("robopain")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
