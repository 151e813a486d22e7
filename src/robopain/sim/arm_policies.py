"""Fixed policies for the Rotating Bar arms: hold still, move randomly, reach the target.

A policy is a callable ``policy(observation, rng) -> action`` (normalised joint
targets, ``float (4 * num_arms,)``), as in :mod:`robopain.sim.policies`. None of them
reads contact ground truth or the bar's state:

* ``stationary``: hold the home pose (straight up, clear of the bar);
* ``random``: uniform random targets, each held for 1..``max_hold`` control steps;
* ``reach``: inverse kinematics on the arm's own kinematic model (damped least
  squares on the end effector's position) toward the observed target; it ignores
  the bar, so the bar strikes it whenever it sweeps through the target.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from robopain.sim.policies import HeldRandom
from robopain.sim.rotating_bar import HOME_POSE, RotatingBarEnv
from robopain.sim.rotating_bar_scene import JOINTS_PER_ARM

ArmPolicy = Callable[[dict[str, np.ndarray], np.random.Generator], np.ndarray]
ARM_POLICY_NAMES = ("stationary", "random", "reach")
READY_POSE: tuple[float, ...] = (0.0, 0.8, -1.2, -0.6)  # yaw (replaced), shoulder, elbow, wrist (rad)


def make_arm_policy(name: str, env: RotatingBarEnv, max_hold: int = 8) -> ArmPolicy:
    """The policy called ``name`` (:data:`ARM_POLICY_NAMES`) for ``env``'s arms."""
    if name == "stationary":
        home = env.normalised_action(np.array(HOME_POSE * env.num_arms))
        return lambda observation, rng: home.copy()
    if name == "random":
        return HeldRandom(env.action_space, max_hold)
    if name == "reach":
        return ReachPolicy(env)
    raise ValueError(f"unknown arm policy {name!r}: choose one of {', '.join(ARM_POLICY_NAMES)}")


class ReachPolicy:
    """Damped-least-squares inverse kinematics toward each arm's observed target.

    Each step solves from two starts, the current joint angles and a bent "ready"
    posture turned toward the target (the straight-up home pose is singular, and
    the current angles can sit in a joint-limited local minimum), and commands the
    solution nearer the target.

    Args:
        env: the env whose arms it drives (its kinematic model is copied; its contact
            ground truth is never read).
        iterations: IK iterations per control step.
        damping: the damped least squares' lambda (m).
    """

    def __init__(self, env: RotatingBarEnv, iterations: int = 8, damping: float = 0.05) -> None:
        self.env = env
        self.model = env.model
        self.data = mujoco.MjData(env.model)
        self.num_arms = env.num_arms
        self.iterations, self.damping = iterations, damping
        self._qpos_ids, self._qvel_ids, self._sites = env.joint_qpos_ids, env.joint_dof_ids, env.ee_site_ids
        self._jacobian = np.zeros((3, self.model.nv))
        self._bases = np.array(env.arm_bases)  # (arms, 2) x, y of each pedestal (m)

    def __call__(self, observation: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        state = observation["state"].astype(np.float64).reshape(self.num_arms, -1)
        targets = observation["target"].astype(np.float64).reshape(self.num_arms, 3)
        current = state[:, :JOINTS_PER_ARM].ravel()
        ready = np.array(READY_POSE * self.num_arms)
        bases = self._bases
        ready[::JOINTS_PER_ARM] = np.arctan2(targets[:, 1] - bases[:, 1], targets[:, 0] - bases[:, 0])
        solutions = [self._solve(start, targets) for start in (current, ready)]
        angles = current.copy()
        for arm in range(self.num_arms):
            joints = slice(arm * JOINTS_PER_ARM, (arm + 1) * JOINTS_PER_ARM)
            chosen = min(solutions, key=lambda solution: solution[1][arm])
            angles[joints] = chosen[0][joints]
        return self.env.normalised_action(angles)

    def _solve(self, start: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles after ``iterations`` DLS steps from ``start``, and each arm's remaining error (m)."""
        angles = start.copy()
        for _ in range(self.iterations):
            self._forward(angles)
            for arm, site in enumerate(self._sites):
                joints = slice(arm * JOINTS_PER_ARM, (arm + 1) * JOINTS_PER_ARM)
                error = targets[arm] - self.data.site_xpos[site]
                mujoco.mj_jacSite(self.model, self.data, self._jacobian, None, site)
                jacobian = self._jacobian[:, self._qvel_ids[joints]]
                gram = jacobian @ jacobian.T + self.damping**2 * np.eye(3)
                angles[joints] += jacobian.T @ np.linalg.solve(gram, error)
            angles = np.clip(angles, self.env.joint_low, self.env.joint_high)
        self._forward(angles)
        errors = np.linalg.norm(targets - self.data.site_xpos[self._sites], axis=1)
        return angles, errors

    def _forward(self, angles: np.ndarray) -> None:
        self.data.qpos[self._qpos_ids] = angles
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
