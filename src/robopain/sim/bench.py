"""Speed and memory figures of the Dodge Ball benchmark (``robopain sim bench``).

Every figure comes from one process run, interleaved over ``rounds`` so that the
machine's noise hits all of them alike; the median over rounds is reported.

* physics only: ``camera_observation=False``, control steps/s, 1 and 8 balls, and 1 ball
  with the IMU (``imu=True``: the sensors read after every sub-step);
* camera: the default 64x64 body camera, 1 and 8 balls;
* floor: the same episodes replayed as bare ``substeps x mj_step`` plus one render
  per control step, with identical controls (the env's overhead is measured
  against it), and as bare ``mj_step`` calls alone (the physics-only floor);
* async: ``gymnasium.make_vec(..., 2, vectorization_mode="async")`` after the parent
  process has already rendered, total steps/s over both envs; beside it, the same
  ``AsyncVectorEnv`` over a dummy env that only burns one Dodge Ball step's CPU time
  (the ceiling any env of that cost reaches on this machine);
* peer: Gymnasium's ``Hopper-v5`` with ``render_mode="rgb_array"`` at 64x64 (step +
  render) as shipped and with our fast offscreen settings, and without rendering;
* batched: 8 eight-ball envs (camera, and state only) in :class:`robopain.sim.vector.
  BatchedVectorEnv` with its default processes (one per core: this one and a worker per
  further core), and beside them Gymnasium's ``AsyncVectorEnv`` over the same 8 envs,
  total steps/s, each against one plain env; and the machine's ceiling for any two
  processes: two that each step one plain env at the same time, exchanging no message,
  and the same for the batched env's layout, two that each step four plain worlds in turn;
* memory: resident set size of a fresh process holding one camera env, and what each
  eight-ball camera world beyond the first adds to a process (a worker's block);
* Rotating Bar: physics only, the 64x64 workspace camera, and the two-arm variant's
  camera, control steps/s over held random actions (the arm keeps moving through
  the bar's sweep, so strikes are checked at every sub-step).

Single-env figures run pinned to one CPU core where the OS allows it.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import mujoco
import numpy as np

import robopain.sim  # noqa: F401  (registers the environments)
from robopain.sim.arm_policies import make_arm_policy
from robopain.sim.vector import make_vec

ONE_BALL_ID = "robopain/DodgeBall-v0"
EIGHT_BALL_ID = "robopain/DodgeBall8-v0"
BAR_ID = "robopain/RotatingBar-v0"
TWO_ARM_BAR_ID = "robopain/RotatingBarTwoArms-v0"


@dataclass
class BenchResults:
    seconds: float
    rounds: int
    steps_per_s: dict[str, list[float]] = field(default_factory=dict)
    memory_mb: dict[str, float] = field(default_factory=dict)
    progress: Callable[[str, float], None] | None = None
    """Told each measurement as it is made: ``progress(name, steps/s)``."""

    def add(self, name: str, value: float) -> None:
        self.steps_per_s.setdefault(name, []).append(value)
        if self.progress is not None:
            self.progress(name, value)

    def median(self, name: str) -> float:
        return statistics.median(self.steps_per_s[name])

    def figures(self) -> dict[str, float]:
        """Medians plus the derived ratios."""
        out = {name: self.median(name) for name in self.steps_per_s}
        for balls in ("1", "8"):
            env, floor = out.get(f"camera_{balls}ball"), out.get(f"floor_{balls}ball")
            if env and floor:
                out[f"overhead_{balls}ball_pct"] = 100.0 * (floor / env - 1.0)
            physics, physics_floor = out.get(f"physics_{balls}ball"), out.get(f"physics_floor_{balls}ball")
            if physics and physics_floor:
                out[f"physics_{balls}ball_vs_floor"] = physics / physics_floor
        if "async2_1ball" in out:
            out["async2_speedup"] = out["async2_1ball"] / out["camera_1ball"]
            out["async2_speedup_8ball"] = out["async2_8ball"] / out["camera_8ball"]
            out["busy_async2_speedup"] = out["busy_async2"] / out["busy_sync1"]
        for kind, plain in (("camera", "camera_8ball"), ("state", "physics_8ball")):
            if f"batched8_{kind}" in out:
                out[f"batched8_{kind}_vs_one_env"] = out[f"batched8_{kind}"] / out[plain]
                out[f"batched8_{kind}_vs_async8"] = out[f"batched8_{kind}"] / out[f"async8_{kind}"]
            for ceiling in (f"independent2_{kind}", f"independent2_blocks_{kind}"):
                if ceiling in out:
                    out[f"{ceiling}_vs_one_env"] = out[ceiling] / out[plain]
        if "hopper_render" in out:
            out["ratio_vs_hopper_render"] = out["camera_1ball"] / out["hopper_render"]
            out["ratio_vs_hopper_render_fast"] = out["camera_1ball"] / out["hopper_render_fast"]
            out["ratio_vs_hopper_physics"] = out["physics_1ball"] / out["hopper_physics"]
        return out


def _pin_to_one_core() -> set[int] | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    return cores


def _unpin(cores: set[int] | None) -> None:
    if cores is not None:
        os.sched_setaffinity(0, cores)


@dataclass
class _Episode:
    seed: int
    actions: list[int]
    start_qpos: np.ndarray
    start_qvel: np.ndarray
    start_gravcomp: np.ndarray
    controls: list[np.ndarray]


def _record_episodes(env_id: str, seconds: float, seed: int) -> list[_Episode]:
    """Seeds, random actions and the resulting wheel controls for ~``seconds`` of stepping."""
    env = gym.make(env_id, camera_observation=False)
    core = env.unwrapped
    rng = np.random.default_rng(seed)
    episodes, start, steps = [], time.perf_counter(), 0
    while time.perf_counter() - start < seconds or not episodes:
        episode_seed = seed + len(episodes)
        env.reset(seed=episode_seed)
        record = _Episode(
            episode_seed, [], core.data.qpos.copy(), core.data.qvel.copy(), core.model.body_gravcomp.copy(), []
        )
        done = False
        while not done:
            action = int(rng.integers(5))
            _, _, terminated, truncated, _ = env.step(action)
            record.actions.append(action)
            record.controls.append(core.data.ctrl.copy())
            done = terminated or truncated
            steps += 1
        episodes.append(record)
    env.close()
    return episodes


def _record_bar_episodes(env_id: str, seconds: float, seed: int) -> list[_Episode]:
    """Seeds and held random arm actions for ~``seconds`` of Rotating Bar stepping."""
    env = gym.make(env_id, camera_observation=False)
    policy, rng = make_arm_policy("random", env.unwrapped), np.random.default_rng(seed)
    episodes, start = [], time.perf_counter()
    while time.perf_counter() - start < seconds or not episodes:
        record = _Episode(seed + len(episodes), [], np.empty(0), np.empty(0), np.empty(0), [])
        observation, _ = env.reset(seed=record.seed)
        done = False
        while not done:
            action = policy(observation, rng)
            observation, _, terminated, truncated, _ = env.step(action)
            record.actions.append(action)
            done = terminated or truncated
        episodes.append(record)
    env.close()
    return episodes


def _time_env(env: gym.Env, episodes: list[_Episode]) -> float:
    steps = 0
    start = time.perf_counter()
    for episode in episodes:
        env.reset(seed=episode.seed)
        for action in episode.actions:
            env.step(action)
        steps += len(episode.actions)
    return steps / (time.perf_counter() - start)


def _time_floor(
    model: mujoco.MjModel, substeps: int, episodes: list[_Episode], height: int, width: int, render: bool = True
) -> float:
    """Bare MuJoCo replay of ``episodes``: substeps x mj_step (+ one render) per step."""
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height, width) if render else None
    steps = 0
    start = time.perf_counter()
    for episode in episodes:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = episode.start_qpos
        data.qvel[:] = episode.start_qvel
        model.body_gravcomp[:] = episode.start_gravcomp
        mujoco.mj_forward(model, data)
        if renderer is not None:
            renderer.update_scene(data, camera="robot_camera")
            renderer.render()
        for control in episode.controls:
            data.ctrl[:] = control
            for _ in range(substeps):
                mujoco.mj_step(model, data)
            if renderer is not None:
                renderer.update_scene(data, camera="robot_camera")
                renderer.render()
        steps += len(episode.controls)
    elapsed = time.perf_counter() - start
    if renderer is not None:
        renderer.close()
    return steps / elapsed


def _time_loop(step: Callable[[], bool], reset: Callable[[], None], seconds: float) -> float:
    reset()
    steps = 0
    start = time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        if step():
            reset()
        steps += 1
    return steps / elapsed


def _time_async(env_id: str, seconds: float, seed: int) -> float:
    """Total control steps/s of two async envs (``AsyncVectorEnv``, default start method)."""
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="async")
    rng = np.random.default_rng(seed)
    envs.reset(seed=seed)
    actions = rng.integers(5, size=(1000, 2))
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        envs.step(actions[steps % 1000])
        steps += 1
    envs.close()
    return 2 * steps / elapsed


VECTOR_WORLDS = 8


def _time_vector(envs: gym.vector.VectorEnv, seconds: float, seed: int) -> float:
    """Total control steps/s of a vector env over random actions (its start-up not counted)."""
    rng = np.random.default_rng(seed)
    envs.reset(seed=seed)
    actions = rng.integers(5, size=(1000, envs.num_envs))
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        envs.step(actions[steps % 1000])
        steps += 1
    envs.close()
    return envs.num_envs * steps / elapsed


def _time_batched(camera: bool, seconds: float, seed: int) -> float:
    envs = make_vec(EIGHT_BALL_ID, VECTOR_WORLDS, camera_observation=camera)  # a process per core
    return _time_vector(envs, seconds, seed)


def _time_async8(camera: bool, seconds: float, seed: int) -> float:
    envs = gym.make_vec(EIGHT_BALL_ID, num_envs=VECTOR_WORLDS, vectorization_mode="async", camera_observation=camera)
    return _time_vector(envs, seconds, seed)


class _BusyEnv(gym.Env):
    """Dodge Ball's spaces, a fixed CPU cost per step and no info: what any env of that
    cost could gain from ``AsyncVectorEnv`` on this machine."""

    def __init__(self, step_seconds: float) -> None:
        self.step_seconds = step_seconds
        template = gym.make(ONE_BALL_ID, camera_observation=True).unwrapped
        self.observation_space, self.action_space = template.observation_space, template.action_space
        self._observation = {k: np.zeros(v.shape, v.dtype) for k, v in self.observation_space.spaces.items()}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._observation, {}

    def step(self, action):
        end = time.perf_counter() + self.step_seconds
        while time.perf_counter() < end:
            pass
        return self._observation, 0.0, False, False, {}


def _time_busy_vector(step_seconds: float, seconds: float, asynchronous: bool) -> float:
    """Total steps/s of ``_BusyEnv``: 1 env in-process, or 2 in ``AsyncVectorEnv``."""
    if asynchronous:
        envs = gym.vector.AsyncVectorEnv([lambda: _BusyEnv(step_seconds)] * 2)
    else:
        envs = gym.vector.SyncVectorEnv([lambda: _BusyEnv(step_seconds)])
    envs.reset(seed=0)
    actions = np.zeros(envs.num_envs, dtype=np.int64)
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        envs.step(actions)
        steps += 1
    envs.close()
    return envs.num_envs * steps / elapsed


def _steps_alone(env_id: str, camera: bool, seconds: float, seed: int, start_together, worlds: int = 1) -> float:
    """Steps/s of ``worlds`` plain envs stepped in turn for ``seconds`` in this process (all
    worlds' steps counted), once every process of the pair is ready (``start_together``: a
    barrier)."""
    envs = [gym.make(env_id, camera_observation=camera) for _ in range(worlds)]
    for k, env in enumerate(envs):
        env.reset(seed=seed + 1000 * k)
    actions = np.random.default_rng(seed).integers(5, size=1000).tolist()
    start_together.wait()
    return time_plain_envs(envs, actions, seconds)


def time_plain_env(env: gym.Env, actions: list[int], seconds: float) -> float:
    """Control steps/s of ``env`` (already reset) stepped for ``seconds`` over ``actions`` in
    a cycle, reset whenever an episode ends; the env is closed after."""
    return time_plain_envs([env], actions, seconds)


def time_plain_envs(envs: list[gym.Env], actions: list[int], seconds: float) -> float:
    """Total control steps/s of ``envs`` (already reset) stepped in turn, as :func:`time_plain_env`
    steps one; all are closed after."""
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        action = actions[steps % len(actions)]
        for env in envs:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += 1
    for env in envs:
        env.close()
    return len(envs) * steps / elapsed


def _time_independent_pair(camera: bool, seconds: float, seed: int, worlds: int = 1) -> float:
    """Total steps/s of two processes that each step ``worlds`` plain eight-ball envs (in turn)
    at the same time, with no message between them: with one world, the most that any two
    processes get from this machine's cores (its hardware ceiling for a vector env over 2
    processes); with ``VECTOR_WORLDS / 2``, the same for the batched env's layout of worlds."""
    context = multiprocessing.get_context("forkserver")
    with context.Manager() as manager, context.Pool(2) as pool:
        barrier = manager.Barrier(2)
        arguments = [(EIGHT_BALL_ID, camera, seconds, seed + k, barrier, worlds) for k in range(2)]
        return float(sum(pool.starmap(_steps_alone, arguments)))


def _time_hopper(render: bool, seconds: float, seed: int, fast_visuals: bool = False) -> float:
    """Hopper-v5 steps/s; ``fast_visuals`` applies our scenes' offscreen settings first
    (no shadows, no multisampling, a 64x64 offscreen buffer) for a like-for-like peer."""
    env = gym.make("Hopper-v5", render_mode="rgb_array" if render else None, width=64, height=64)
    if fast_visuals:  # before the first render, which creates the GL context
        vis = env.unwrapped.model.vis
        vis.quality.shadowsize, vis.quality.offsamples = 0, 0
        vis.global_.offwidth, vis.global_.offheight = 64, 64
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(1000, *env.action_space.shape)).astype(np.float32)
    counter = [0]

    def step() -> bool:
        _, _, terminated, truncated, _ = env.step(actions[counter[0] % 1000])
        counter[0] += 1
        if render:
            env.render()
        return terminated or truncated

    rate = _time_loop(step, lambda: env.reset(seed=seed), seconds)
    env.close()
    return rate


MEMORY_PROBE = """
import gymnasium as gym, robopain.sim
def rss():
    with open('/proc/self/status') as f:
        fields = dict(line.split(':', 1) for line in f)
    return [int(fields[k].split()[0]) / 1024 for k in ('VmRSS', 'RssAnon', 'RssFile')]
before = rss()
env = gym.make('{env_id}')
env.reset(seed=0)
for i in range(300):
    *_, term, trunc, _ = env.step(i % 5)
    if term or trunc: env.reset()
print(*before, *rss())
"""


WORLDS_PROBE = """
import robopain.sim
from robopain.sim.dodgeball import DodgeBallEnv
def rss():
    with open('/proc/self/status') as f:
        return int(dict(line.split(':', 1) for line in f)['VmRSS'].split()[0]) / 1024
worlds, sizes = [], []
for k in range({worlds}):
    env = DodgeBallEnv(8)
    env.reset(seed=k)
    for i in range(100):
        env.step(i % 5)
    worlds.append(env)
    sizes.append(rss())
print(*sizes)
"""


def measure_world_memory(worlds: int = 4) -> dict[str, float]:
    """Resident memory (MB) a process holding eight-ball camera worlds (as a batched worker
    does) adds per world beyond the first: ``(RSS with worlds - RSS with one) / (worlds - 1)``."""
    if not os.path.exists("/proc/self/status"):
        return {}
    output = subprocess.run(
        [sys.executable, "-c", WORLDS_PROBE.format(worlds=worlds)], capture_output=True, text=True, check=True
    ).stdout.split()
    sizes = [float(v) for v in output[-worlds:]]
    return {"rss_first_world_mb": sizes[0], "rss_per_further_world_mb": (sizes[-1] - sizes[0]) / (worlds - 1)}


def measure_memory(env_id: str = ONE_BALL_ID) -> dict[str, float]:
    """Resident memory (MB) of a fresh process: after ``import robopain.sim``, and with one
    camera env stepped 300 times; split into anonymous memory and file-backed pages
    (shared-library code such as Mesa's libLLVM, shared by every process mapping it)."""
    if not os.path.exists("/proc/self/status"):
        return {}
    output = subprocess.run(
        [sys.executable, "-c", MEMORY_PROBE.format(env_id=env_id)], capture_output=True, text=True, check=True
    ).stdout.split()
    before, _, _, after, anon, file_backed = (float(v) for v in output[-6:])
    return {
        "rss_after_import_mb": before,
        "rss_one_env_mb": after,
        "rss_env_increment_mb": after - before,
        "rss_one_env_anonymous_mb": anon,
        "rss_one_env_file_backed_mb": file_backed,
    }


def run_benchmark(
    seconds: float = 2.0,
    rounds: int = 3,
    seed: int = 0,
    peer: bool = True,
    progress: Callable[[str, float], None] | None = None,
) -> BenchResults:
    """Measure every figure ``rounds`` times, interleaved; see the module docstring.
    ``progress(name, value)`` after each measurement."""
    results = BenchResults(seconds=seconds, rounds=rounds, progress=progress)
    recorded = {
        balls: _record_episodes(env_id, seconds, seed) for balls, env_id in (("1", ONE_BALL_ID), ("8", EIGHT_BALL_ID))
    }
    bar_episodes = {env_id: _record_bar_episodes(env_id, seconds, seed) for env_id in (BAR_ID, TWO_ARM_BAR_ID)}
    for _ in range(rounds):
        cores = _pin_to_one_core()
        for name, env_id, camera in (
            ("bar_physics", BAR_ID, False),
            ("bar_camera", BAR_ID, True),
            ("bar_camera_2arms", TWO_ARM_BAR_ID, True),
        ):
            env = gym.make(env_id, camera_observation=camera)
            results.add(name, _time_env(env, bar_episodes[env_id]))
            env.close()
        for balls, env_id in (("1", ONE_BALL_ID), ("8", EIGHT_BALL_ID)):
            episodes = recorded[balls]
            physics = gym.make(env_id, camera_observation=False)
            results.add(f"physics_{balls}ball", _time_env(physics, episodes))
            if balls == "1":  # the same episodes feeling at the physics rate (the IMU draws its own noise)
                with_imu = gym.make(env_id, camera_observation=False, imu=True)
                results.add("physics_imu_1ball", _time_env(with_imu, episodes))
                with_imu.close()
            core = physics.unwrapped
            results.add(f"physics_floor_{balls}ball", _time_floor(core.model, core.substeps, episodes, 1, 1, False))
            physics.close()
            camera = gym.make(env_id)
            results.add(f"camera_{balls}ball", _time_env(camera, episodes))
            core = camera.unwrapped
            results.add(f"floor_{balls}ball", _time_floor(core.model, core.substeps, episodes, *core.image_size))
            camera.close()
        if peer:
            results.add("hopper_physics", _time_hopper(False, seconds, seed))
            results.add("hopper_render", _time_hopper(True, seconds, seed))
            results.add("hopper_render_fast", _time_hopper(True, seconds, seed, fast_visuals=True))
        _unpin(cores)
        results.add("async2_1ball", _time_async(ONE_BALL_ID, seconds, seed))
        results.add("async2_8ball", _time_async(EIGHT_BALL_ID, seconds, seed))
        step_seconds = 1.0 / results.steps_per_s["camera_1ball"][-1]
        results.add("busy_sync1", _time_busy_vector(step_seconds, seconds, asynchronous=False))
        results.add("busy_async2", _time_busy_vector(step_seconds, seconds, asynchronous=True))
        for camera, kind in ((True, "camera"), (False, "state")):
            results.add(f"batched8_{kind}", _time_batched(camera, seconds, seed))
            results.add(f"async8_{kind}", _time_async8(camera, seconds, seed))
            results.add(f"independent2_{kind}", _time_independent_pair(camera, seconds, seed))
            blocks = _time_independent_pair(camera, seconds, seed, VECTOR_WORLDS // 2)
            results.add(f"independent2_blocks_{kind}", blocks)
    results.memory_mb = measure_memory() | measure_world_memory()
    return results


FIGURE_LABELS: dict[str, str] = {
    "physics_1ball": "physics only, 1 ball (steps/s, one core)",
    "physics_8ball": "physics only, 8 balls (steps/s, one core)",
    "physics_floor_1ball": "physics floor: substeps x mj_step, 1 ball (steps/s)",
    "physics_floor_8ball": "physics floor: substeps x mj_step, 8 balls (steps/s)",
    "camera_1ball": "64x64 camera, 1 ball (steps/s, one core)",
    "camera_8ball": "64x64 camera, 8 balls (steps/s, one core)",
    "floor_1ball": "floor: substeps x mj_step + render, 1 ball (steps/s)",
    "floor_8ball": "floor: substeps x mj_step + render, 8 balls (steps/s)",
    "physics_imu_1ball": "physics only with the IMU (imu=True), 1 ball (steps/s, one core)",
    "physics_1ball_vs_floor": "physics only / its bare mj_step floor, 1 ball (target >= 0.9)",
    "physics_8ball_vs_floor": "physics only / its bare mj_step floor, 8 balls (target >= 0.9)",
    "overhead_1ball_pct": "env overhead above the floor, 1 ball (%)",
    "overhead_8ball_pct": "env overhead above the floor, 8 balls (%)",
    "async2_1ball": "make_vec 2 async envs, 64x64 camera, 1 ball (total steps/s)",
    "async2_8ball": "make_vec 2 async envs, 64x64 camera, 8 balls (total steps/s)",
    "busy_sync1": "ceiling check: 1 env of the same step cost, no info (steps/s)",
    "busy_async2": "ceiling check: 2 async envs of the same step cost, no info (total steps/s)",
    "async2_speedup": "2 async envs / one env, 1 ball",
    "async2_speedup_8ball": "2 async envs / one env, 8 balls",
    "busy_async2_speedup": "ceiling: AsyncVectorEnv speed-up for an env of this step cost",
    "hopper_physics": "peer: Hopper-v5, no render (steps/s, one core)",
    "hopper_render": "peer: Hopper-v5 rgb_array 64x64 as shipped, step + render (steps/s, one core)",
    "hopper_render_fast": "peer: Hopper-v5 rgb_array 64x64, our fast visual settings (steps/s, one core)",
    "ratio_vs_hopper_render": "DodgeBall camera / Hopper rgb_array as shipped",
    "ratio_vs_hopper_render_fast": "DodgeBall camera / Hopper rgb_array with fast settings",
    "ratio_vs_hopper_physics": "DodgeBall physics / Hopper physics",
    "bar_physics": "Rotating Bar, physics only, random arm (steps/s, one core)",
    "bar_camera": "Rotating Bar, 64x64 workspace camera, random arm (steps/s, one core)",
    "bar_camera_2arms": "Rotating Bar, two arms, 64x64 camera (steps/s, one core)",
    "batched8_camera": "batched: 8 camera envs, 8 balls, a process per core (total steps/s)",
    "async8_camera": "AsyncVectorEnv: the same 8 camera envs (total steps/s)",
    "batched8_state": "batched: 8 state-only envs, 8 balls, a process per core (total steps/s)",
    "async8_state": "AsyncVectorEnv: the same 8 state-only envs (total steps/s)",
    "independent2_camera": "ceiling: 2 processes, each one plain 8-ball camera env, no messages (total steps/s)",
    "independent2_state": "ceiling: 2 processes, each one plain 8-ball state-only env, no messages (total steps/s)",
    "independent2_camera_vs_one_env": "ceiling: 2 independent camera env processes / one plain camera env",
    "independent2_state_vs_one_env": "ceiling: 2 independent state-only env processes / one plain state-only env",
    "independent2_blocks_camera": "ceiling: 2 processes, each 4 plain 8-ball camera envs in turn (total steps/s)",
    "independent2_blocks_state": "ceiling: 2 processes, each 4 plain 8-ball state-only envs in turn (total steps/s)",
    "independent2_blocks_camera_vs_one_env": "ceiling of the batched layout, camera / one plain camera env",
    "independent2_blocks_state_vs_one_env": "ceiling of the batched layout, state only / one plain state-only env",
    "batched8_camera_vs_one_env": "batched 8 camera envs / one plain camera env (target >= 1.8)",
    "batched8_camera_vs_async8": "batched 8 camera envs / AsyncVectorEnv (target >= 2.5)",
    "batched8_state_vs_one_env": "batched 8 state-only envs / one plain state-only env (target >= 1.8)",
    "batched8_state_vs_async8": "batched 8 state-only envs / AsyncVectorEnv",
}


def format_results(results: BenchResults) -> list[tuple[str, str]]:
    figures = results.figures()
    ratio = ("_vs_", "speedup", "ratio_")  # ratios get two decimals, rates and percentages one
    rows = [
        (FIGURE_LABELS.get(name, name), f"{value:,.2f}" if any(tag in name for tag in ratio) else f"{value:,.1f}")
        for name, value in figures.items()
    ]
    rows += [(f"memory: {name}", f"{value:,.1f}") for name, value in results.memory_mb.items()]
    return rows


def results_json(results: BenchResults) -> str:
    return json.dumps(
        {
            "seconds": results.seconds,
            "rounds": results.rounds,
            "figures": results.figures(),
            "per_round": results.steps_per_s,
            "memory_mb": results.memory_mb,
            "mujoco": mujoco.__version__,
            "gymnasium": gym.__version__,
        },
        indent=2,
    )
