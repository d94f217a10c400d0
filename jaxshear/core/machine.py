"""What the bits and the speed of a run depend on, beside the scene: the CPU, the
instruction set XLA compiles for, the cache sizes and the jaxlib version.

XLA:CPU compiles for the host's instruction set unless ``--xla_cpu_max_isa`` in XLA_FLAGS
caps it. Integer and min-plus arithmetic give the same bits on every instruction set;
float32 ``exp`` and ``log`` (vectorised polynomials), and a multiply followed by an add
(fused into one rounding where the ISA has FMA), do not (docs/randomness.md,
"Reproducibility"). :func:`xla_cpu_isa` is the ISA level XLA targets, recorded in every
result file; :func:`fingerprint` is the machine part of the batch autotuner's cache key.
"""

from __future__ import annotations

import functools
import os
import platform
import re
from pathlib import Path

# XLA's names for x86-64 ISA levels (the values --xla_cpu_max_isa takes), lowest first,
# with the /proc/cpuinfo flags each needs
X86_LEVELS = (
    ("SSE4_2", ("sse4_2",)),
    ("AVX", ("avx",)),
    ("AVX2", ("avx2", "fma")),
    ("AVX512", ("avx512f", "avx512bw", "avx512dq", "avx512vl")),
    ("AVX512_VNNI", ("avx512_vnni",)),
    ("AVX512_BF16", ("avx512_bf16",)),
    ("AMX", ("amx_tile", "amx_int8", "amx_bf16")),
)
LEVEL_NAMES = tuple(name for name, _ in X86_LEVELS)


def _cpuinfo(path: Path = Path("/proc/cpuinfo")) -> dict[str, str]:
    """The first processor's fields of /proc/cpuinfo ({} where there is none)."""
    out: dict[str, str] = {}
    try:
        text = path.read_text()
    except OSError:
        return out
    for line in text.splitlines():
        if not line.strip():
            if out:
                break
            continue
        key, _, value = line.partition(":")
        out.setdefault(key.strip(), value.strip())
    return out


@functools.cache
def cpu_model() -> str:
    """The CPU's model name ("unknown" where the system does not say)."""
    info = _cpuinfo()
    name = info.get("model name") or info.get("Model") or platform.processor()
    return re.sub(r"\s+", " ", name).strip() or "unknown"


def host_isa(flags: set[str] | None = None) -> str:
    """The highest ISA level of :data:`X86_LEVELS` the host CPU has (x86-64, from
    /proc/cpuinfo); on another architecture its name (e.g. "aarch64"); "unknown" where the
    flags cannot be read."""
    machine = platform.machine().lower()
    if flags is None:
        if machine not in ("x86_64", "amd64"):
            return machine or "unknown"
        flags = set(_cpuinfo().get("flags", "").split())
    level = "unknown"
    for name, needs in X86_LEVELS:
        if not all(f in flags for f in needs):
            break
        level = name
    return level


def max_isa_flag(xla_flags: str | None = None) -> str | None:
    """The value of ``--xla_cpu_max_isa`` in XLA_FLAGS (the last one given), or None."""
    text = os.environ.get("XLA_FLAGS", "") if xla_flags is None else xla_flags
    found = re.findall(r"--xla_cpu_max_isa=(\S+)", text)
    return found[-1] if found else None


def effective_isa(host: str, cap: str | None) -> str:
    """The ISA level XLA compiles for: the host's, lowered to ``cap`` where that is a
    lower level XLA knows (an unknown value only warns, and a value above the host's acts
    as the host's)."""
    if cap is None or host not in LEVEL_NAMES:
        return host
    cap = cap.upper()
    if cap not in LEVEL_NAMES:
        return host
    return LEVEL_NAMES[min(LEVEL_NAMES.index(host), LEVEL_NAMES.index(cap))]


def xla_cpu_isa() -> str:
    """The ISA level XLA:CPU targets in this process (host and XLA_FLAGS)."""
    return effective_isa(host_isa(), max_isa_flag())


def l2_bytes(root: Path = Path("/sys/devices/system/cpu/cpu0/cache")) -> int | None:
    """The size of one core's level-2 cache from sysfs, or None where it does not say."""
    try:
        for index in sorted(root.glob("index*")):
            if (index / "level").read_text().strip() != "2":
                continue
            text = (index / "size").read_text().strip().upper()
            scale = {"K": 2**10, "M": 2**20}.get(text[-1:], 1)
            size = int(text.rstrip("KM")) * scale
            if size > 0:
                return size
    except (OSError, ValueError):
        pass
    return None


def fingerprint() -> dict:
    """The machine as the batch autotuner keys it: CPU model, L2 per core, the ISA level
    XLA targets and the jaxlib version (any of them changes the fastest batch)."""
    import jaxlib

    return {
        "cpu_model": cpu_model(),
        "l2_bytes": l2_bytes(),
        "xla_cpu_isa": xla_cpu_isa(),
        "jaxlib": jaxlib.__version__,
    }
