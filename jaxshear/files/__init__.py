"""Files: scenes (TOML), xarray Datasets and netCDF, provenance, checkpoints, figures."""
