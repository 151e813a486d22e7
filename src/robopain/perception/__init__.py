"""Self-supervised perception: the dynamics model, the perturbation detector, anticipation."""
