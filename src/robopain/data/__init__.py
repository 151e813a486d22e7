"""The robot's own data on disk: safe transitions, the HDF5 header every data file gets,
and the crash-safe round files datasets are written with."""
