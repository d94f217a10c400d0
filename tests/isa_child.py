"""What tests/test_portability.py compares between two ISA levels, computed in this
process: the hashes of float32 exp and log over fixed inputs (they tell whether two
settings compile differently) and tiny ensembles in exact, float32 (min-plus) and Gibbs
(T > 0) arithmetic (that any batch gives the same bits on one machine is checked by
tests/test_dynamics.py and tests/test_thermal.py).
``python tests/isa_child.py OUT.json`` writes them for a process of its own (XLA reads
``--xla_cpu_max_isa`` when JAX starts)."""

import hashlib
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

import jaxshear
from jaxshear.core import machine

CONFIGS = {
    "exact": {},
    "float32": {"arithmetic": "float32"},
    "gibbs": {"arithmetic": "float32", "temperature": 0.3},
}


def run(batch, **kw):
    model = jaxshear.model(
        "square", "site", 12, observables=("mean_density", "hamming_distance"), **kw
    )
    res = jaxshear.simulate(
        model, samples=4, steps=300, seed=7, execution=jaxshear.Execution(batch_size=batch)
    )
    return {**res.values, **{f"{k}_window": v for k, v in res.window.items()}}


def collect() -> dict:
    x = jnp.linspace(-20, 0, 100001, dtype=jnp.float32)
    out = {
        "isa": machine.xla_cpu_isa(),
        "exp": hashlib.sha1(np.asarray(jax.jit(jnp.exp)(x)).tobytes()).hexdigest(),
        "log": hashlib.sha1(np.asarray(jax.jit(jnp.log)(-x[:-1])).tobytes()).hexdigest(),
    }
    for name, kw in CONFIGS.items():
        out[name] = {k: v.tolist() for k, v in run(2, **kw).items()}
    return out


if __name__ == "__main__":
    with open(sys.argv[1], "w") as f:
        json.dump(collect(), f)
