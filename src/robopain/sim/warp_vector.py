"""State-only Dodge Ball worlds whose physics runs in MuJoCo Warp (MJWarp), on a GPU or on
Warp's CPU device: the ``[gpu]`` extra (``pip install 'robopain[gpu]'``).

:class:`WarpDodgeBallVectorEnv` is a Gymnasium ``VectorEnv`` of ``num_envs`` Dodge Ball
worlds without camera (``{"state": (num_envs, D)}`` observations, the plain env's
``info`` keys, autoreset ``NEXT_STEP``), for the users of state-only worlds: safe-data
collection, blind learners, planners' rollouts. One ``mujoco_warp.step`` call advances
every world by one physics sub-step; everything else of an episode is the plain env's own
code, run on the host by one :class:`~robopain.sim.dodgeball.DodgeBallEnv` per world that
keeps that world's episode (its generator, launches, wheel noise, ball bookkeeping and
contact tally) and a float64 mirror of its physics state:

1. each world's env checks its action and sets its wheel controls (``_apply_action``);
2. the worlds' positions, velocities, controls, time and ball gravity compensation go to
   the device, which runs the control step's sub-steps; after each one the contact
   sensors come back and a world with a contact tallies it as the plain env does;
3. positions and velocities come back into the mirrors, and each env finishes its step
   (``_finish_step``: launches due, balls done, reward, ``info``).

Simulation time is kept on the host in float64, sub-step by sub-step as MuJoCo counts it,
so the balls launch at the plain env's steps. MJWarp computes in float32, so the worlds'
trajectories equal a plain env's only within a tolerance that grows where contacts make
the motion chaotic; ``tests/sim/test_warp_vector.py`` states and checks it on Warp's CPU
device. MJWarp has no instability warnings: a world whose state stops being finite ends
as a plain env's does (``info["physics_unstable"]``, truncated).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from robopain.sim.dodgeball import DodgeBallEnv
from robopain.sim.dodgeball_scene import CONTACT_SENSOR_DIM, ball_name
from robopain.sim.vector import world_seeds

INSTALL_HINT = "pip install 'robopain[gpu]' (MuJoCo Warp and NVIDIA Warp)"
CONTACTS_PER_WORLD = 64
"""Default contact slots per world (8 balls resting on the floor and touching the robot
and each other use about 30)."""
ROWS_PER_CONTACT = 10
"""Constraint rows of one condim-6 contact in a pyramidal friction cone."""


def import_warp() -> tuple[Any, Any]:
    """``(warp, mujoco_warp)``, or an ImportError that says how to install them."""
    try:
        import mujoco_warp
        import warp
    except ImportError as error:
        raise ImportError(f"the MuJoCo Warp worlds need MuJoCo Warp: {INSTALL_HINT} ({error})") from error
    warp.config.quiet = True  # no banner at start-up
    warp.config.log_level = warp.LOG_WARNING  # no line per kernel module loaded
    return warp, mujoco_warp


class WarpDodgeBallVectorEnv(VectorEnv):
    """``num_envs`` state-only Dodge Ball worlds stepped together by MuJoCo Warp.

    Args:
        num_envs: worlds.
        env_id: a Dodge Ball id (``robopain/DodgeBall-v0``, ``robopain/DodgeBall8-v0``,
            ``robopain/DodgeBall8Tracking-v0``).
        device: a Warp device (``"cpu"``, ``"cuda:0"``; None: Warp's preferred, a GPU when
            there is one).
        info_keys: the ``info`` keys returned (None: all of a plain env's).
        contacts_per_world: contact slots per world on the device.
        **env_kwargs: the plain env's arguments (``camera_observation`` must stay False).

    Seeds and episodes are those of ``num_envs`` plain envs reset with the same seeds, to
    within the tolerance of float32 physics (see the module docstring).
    """

    def __init__(
        self,
        num_envs: int,
        env_id: str = "robopain/DodgeBall8-v0",
        device: str | None = None,
        info_keys: Collection[str] | None = None,
        contacts_per_world: int = CONTACTS_PER_WORLD,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if env_kwargs.get("camera_observation") or env_kwargs.get("render_mode"):
            raise ValueError(
                "MuJoCo Warp worlds are state only: leave camera_observation and render_mode unset "
                "(camera worlds: robopain.sim.vector.make_vec)"
            )
        if isinstance(contacts_per_world, bool) or not isinstance(contacts_per_world, int) or contacts_per_world < 1:
            raise ValueError(f"contacts_per_world must be an integer >= 1, got {contacts_per_world!r}")
        if env_id not in gym.registry:
            raise ValueError(f"unknown env id {env_id!r}")
        self.warp, self.mjw = import_warp()
        env_kwargs = {**env_kwargs, "camera_observation": False}
        self.worlds: list[DodgeBallEnv] = [gym.make(env_id, **env_kwargs).unwrapped for _ in range(num_envs)]
        if not isinstance(self.worlds[0], DodgeBallEnv):
            raise ValueError(f"{env_id} is not a Dodge Ball env; MuJoCo Warp worlds run Dodge Ball only")
        template = self.worlds[0]
        self.num_envs = num_envs
        self.single_observation_space = template.observation_space
        self.single_action_space = template.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**template.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.autoreset_mode = AutoresetMode.NEXT_STEP
        self.render_mode = None
        self.closed = False
        self.info_keys = None if info_keys is None else frozenset(info_keys)
        self.device = self.warp.get_device(device)
        self._timestep = float(template.model.opt.timestep)
        self._ended = np.zeros(num_envs, dtype=bool)
        self._device_reset = np.ones(num_envs, dtype=bool)  # worlds whose device state starts afresh
        with self.warp.ScopedDevice(self.device):
            self._model = self.mjw.put_model(template.model, batch_sizes={"body_gravcomp": num_envs})
            self._model.opt.warn_overflow = 0  # an overflow raises below, naming the setting to raise
            self._data = self.mjw.put_data(
                template.model,
                template.data,
                nworld=num_envs,
                nconmax=contacts_per_world,
                njmax=contacts_per_world * ROWS_PER_CONTACT,
            )
        self._contacts_per_world = contacts_per_world
        first = template.model.sensor(f"{ball_name(0)}_contact").adr[0] if template.num_balls else 0
        self._found_columns = first + CONTACT_SENSOR_DIM * np.arange(template.num_balls)
        """Columns of ``sensordata`` that say whether each ball touches the robot."""

    # --- Gymnasium API -------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset every world: ``seed`` an int (world ``i`` gets ``seed + i``), one seed per
        world, or None."""
        seeds = world_seeds(seed, self.num_envs)
        infos: dict[str, Any] = {}
        observations = []
        for i, (world, world_seed) in enumerate(zip(self.worlds, seeds, strict=True)):
            observation, info = world.reset(seed=world_seed, options=options)
            observations.append(observation)
            infos = self._add_info(infos, self._kept(info), i)
        self._ended[:] = False
        self._device_reset[:] = True
        return self._batch(observations), infos

    def step(self, actions):
        """One control step of every world (``actions``: one per world). A world whose
        episode ended at the previous step is reset instead and ignores its action."""
        actions = self._checked(actions)
        stepping = ~self._ended
        for world, action, steps in zip(self.worlds, actions, stepping, strict=True):
            if steps:
                world._apply_action(action)
                world._tally.start_step()
        self._simulate_control_step(stepping)

        observations, infos = [], {}
        rewards = np.zeros(self.num_envs)
        terminations = np.zeros(self.num_envs, dtype=bool)
        truncations = np.zeros(self.num_envs, dtype=bool)
        for i, world in enumerate(self.worlds):
            if stepping[i]:
                observation, rewards[i], terminations[i], truncations[i], info = world._finish_step(
                    world._stepped_state()
                )
                self._ended[i] = terminations[i] or truncations[i]
            else:  # NEXT_STEP: this step resets the world
                observation, info = world.reset()
                self._ended[i] = False
                self._device_reset[i] = True
            observations.append(observation)
            infos = self._add_info(infos, self._kept(info), i)
        return self._batch(observations), rewards, terminations, truncations, infos

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name(*args, **kwargs)`` (or attribute ``name``) of every world's host env."""
        out = []
        for world in self.worlds:
            attribute = getattr(world, name)
            out.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return tuple(getattr(world, name) for world in self.worlds)

    def close_extras(self, **kwargs: Any) -> None:
        for world in self.worlds:
            world.close()
        self._model = self._data = None  # the device arrays go with the last reference

    # --- the device ----------------------------------------------------------------
    def _simulate_control_step(self, stepping: np.ndarray) -> None:
        """Advance every world by ``substeps`` physics steps on the device, tallying the
        contacts of the ``stepping`` worlds after each one and mirroring their new state."""
        warp, mjw, model, data = self.warp, self.mjw, self._model, self._data
        worlds = self.worlds
        with warp.ScopedDevice(self.device):
            if self._device_reset.any():  # zero what a reset zeroes (warm start, forces, ...)
                mjw.reset_data(model, data, warp.array(self._device_reset, dtype=bool))
                self._device_reset[:] = False
            data.qpos.assign(np.stack([w.data.qpos for w in worlds]).astype(np.float32))
            data.qvel.assign(np.stack([w.data.qvel for w in worlds]).astype(np.float32))
            data.ctrl.assign(np.stack([w.data.ctrl for w in worlds]).astype(np.float32))
            times = np.array([w.data.time for w in worlds])  # float64 on the host, counted as MuJoCo counts it
            data.time.assign(times.astype(np.float32))
            model.body_gravcomp.assign(np.stack([w.model.body_gravcomp for w in worlds]).astype(np.float32))
            for _ in range(worlds[0].substeps):
                mjw.step(model, data)
                times += self._timestep
                sensordata = data.sensordata.numpy()
                touching = stepping & np.any(sensordata[:, self._found_columns] > 0, axis=1)
                for i in np.flatnonzero(touching):  # the rare path, as in the plain env
                    worlds[i].data.time = times[i]
                    worlds[i].data.sensordata[:] = sensordata[i]
                    worlds[i]._record_contacts()
            self._check_overflow()
            qpos, qvel = data.qpos.numpy(), data.qvel.numpy()
        for i in np.flatnonzero(stepping):
            worlds[i].data.time = times[i]
            worlds[i].data.qpos[:] = qpos[i]
            worlds[i].data.qvel[:] = qvel[i]

    def _check_overflow(self) -> None:
        flags = self._data.overflow.numpy()
        if np.any(flags):
            kinds = self.mjw.OverflowType(int(np.bitwise_or.reduce(flags)))
            raise RuntimeError(
                f"MuJoCo Warp ran out of room in worlds {np.flatnonzero(flags).tolist()} ({kinds!r}); "
                f"make the env with a larger contacts_per_world (now {self._contacts_per_world})"
            )

    # --- helpers -------------------------------------------------------------------
    def _checked(self, actions: Any) -> list[int]:
        """``actions`` as one int per world, all checked before any world moves."""
        values = np.asarray(actions)
        if values.shape != (self.num_envs,):
            raise ValueError(f"step needs one action per world ({self.num_envs}), got shape {values.shape}")
        n = self.single_action_space.n
        if not np.issubdtype(values.dtype, np.integer) or values.min() < 0 or values.max() >= n:
            raise ValueError(f"actions must be integers in [0, {n - 1}], got {values.tolist()}")
        return values.tolist()

    def _kept(self, info: dict[str, Any]) -> dict[str, Any]:
        return info if self.info_keys is None else {k: v for k, v in info.items() if k in self.info_keys}

    def _batch(self, observations: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {key: np.stack([o[key] for o in observations]) for key in self.single_observation_space.spaces}
