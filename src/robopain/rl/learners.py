"""The learners of the RL study, one :class:`LearnerSpec` each: what a learner's name means.

A learner is an algorithm (Monte-Carlo policy gradient, PPO, DQN or held-action Q), the network
it trains, what it sees and what rewards it. The study looks a name up in
:data:`LEARNER_SPECS` and asks the spec; nothing parses the name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from robopain.rl.networks import NETWORKS


@dataclass(frozen=True)
class LearnerSpec:
    """One learner: ``name`` is what configs, run directories and reports call it."""

    name: str
    algorithm: Literal["reinforce", "ppo", "dqn", "qrdqn", "heldq"]
    """Monte-Carlo policy gradient (:mod:`robopain.rl.reinforce`), PPO (:mod:`robopain.rl.ppo`),
    DQN or quantile-regression DQN (:mod:`robopain.rl.dqn`) or held-action Q
    (:mod:`robopain.rl.held_q`)."""
    network: str | None = None
    """Policy gradient: its policy network (a key of :data:`robopain.rl.networks.NETWORKS`)."""
    recurrent: bool = False
    """PPO: the recurrent (LSTM) policy of sb3-contrib instead of the feed-forward CNN."""
    sees: bool = True
    """Its observation holds the camera frames; False: state and last action only (blind)."""
    reward: Literal["pain", "ground_truth"] = "pain"
    """What rewards it: the detector's pain, or the simulator's hits (an upper bound)."""

    @property
    def feels_fear(self) -> bool:
        """Whether fear shaping (:mod:`robopain.rl.fear`), when configured, is added to its reward:
        for learners that see, held-action Q excepted (it reads only whether a step's reward is
        negative, and fear moves every step's reward)."""
        return self.sees and self.algorithm != "heldq"


#: Every learner of the study, by name.
LEARNER_SPECS: dict[str, LearnerSpec] = {
    spec.name: spec
    for spec in (
        *(LearnerSpec(f"reinforce_{network}", "reinforce", network=network) for network in NETWORKS),
        LearnerSpec("ppo_cnn", "ppo"),
        LearnerSpec("ppo_lstm", "ppo", recurrent=True),
        LearnerSpec("ppo_blind", "ppo", sees=False),
        LearnerSpec("ppo_ground_truth", "ppo", reward="ground_truth"),
        LearnerSpec("dqn_cnn", "dqn"),
        LearnerSpec("qrdqn_cnn", "qrdqn"),
        LearnerSpec("heldq_cnn", "heldq"),
        LearnerSpec("heldq_ground_truth", "heldq", reward="ground_truth"),
    )
}
