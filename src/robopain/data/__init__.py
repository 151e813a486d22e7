"""The robot's own data on disk: safe transitions, the HDF5 header every data file gets,
the crash-safe round files datasets are written with, and the arm's body settings."""
