"""Runs of scenes: the memory plan, what exists at an output, `run` in this process with
resume, extension, checkpoints and merges."""
