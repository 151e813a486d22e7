"""robopain: learned robotic pain - benchmarks, perturbation detection, anticipation, RL.

``import robopain`` registers the Gymnasium environments (``robopain/DodgeBall-v0``,
``robopain/DodgeBall8-v0``) and sets up headless MuJoCo rendering.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("robopain")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

from robopain import sim  # noqa: E402,F401  (registers the environments)
