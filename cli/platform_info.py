"""What platform a record was made on: the CPU, the instructions its math libraries use, versions, threads.

A run is a function of its code version, config, inputs and platform: on the same platform a rerun
is bit-identical; on another (other CPU kernels: AVX2 against AVX-512, another BLAS) it is another
sample of the same method, to be read against the record's interval. Records say which they were.
"""

from __future__ import annotations

import os
import platform
from importlib.metadata import PackageNotFoundError, version

BF16_FLAGS = ("avx512_bf16", "amx_bf16")


def cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def native_bf16() -> bool:
    """Whether the CPU has bfloat16 instructions (without them, bf16 autocast is emulated and slow)."""
    return any(flag in cpu_flags() for flag in BF16_FLAGS)


def _version(package: str) -> str | None:
    try:
        return version(package)
    except PackageNotFoundError:
        return None


def platform_info() -> dict:
    """The platform, as a record keeps it (plain JSON values)."""
    import torch

    return {
        "cpu": cpu_model(),
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),  # the ISA torch's kernels use
        "bf16_instructions": sorted(f for f in BF16_FLAGS if f in cpu_flags()),
        "os": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": _version("numpy"),
        "pybullet": _version("pybullet"),
        "torch_threads": torch.get_num_threads(),
        "env": {
            k: os.environ[k] for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_CORETYPE") if k in os.environ
        },
    }


def same_platform(a: dict | None, b: dict | None) -> bool:
    """Whether two records' platforms compute alike (CPU, kernels and versions; not thread counts)."""
    keys = ("cpu", "machine", "torch_cpu_capability", "torch", "numpy", "pybullet")
    return bool(a) and bool(b) and all(a.get(k) == b.get(k) for k in keys)
