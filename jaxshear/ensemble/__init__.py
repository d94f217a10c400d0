"""Ensembles: `simulate` (:mod:`.simulation`), the compiled batch kernels, the host loop,
results, `jaxshear.model`, statics, memory plans and the autotuned batch."""
