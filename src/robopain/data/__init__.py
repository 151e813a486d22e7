"""Datasets: MNIST from its original IDX files, safe transitions, detector-labelled videos,
and the crash-safe round files both are written with."""
