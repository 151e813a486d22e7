"""Datasets: MNIST from its original IDX files (more to come: rollouts, videos)."""
