"""Intrinsic-reward reinforcement learning (thesis chapter 5): the detector's pain as the only reward."""
