"""Runs past one machine: a scene's parts as Dask tasks (a local cluster, any client, or a
batch-system cluster through dask-jobqueue)."""
