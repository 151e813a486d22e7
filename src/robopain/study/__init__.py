"""Stages of ``robopain run`` and the run configuration."""
