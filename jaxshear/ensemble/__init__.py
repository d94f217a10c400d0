"""Ensembles: `simulate` (:mod:`.simulation`), the compiled batch kernels, the host loop,
results, the keyword form, statics, memory plans and the autotuned batch."""
