"""The machine a figure was measured on, in one line: ``lscpu``'s model name, the CPUs, the
vector-instruction flags that change torch's CPU kernels, and the torch version.

    python benchmarks/machine.py
"""

from __future__ import annotations

import os
import platform
import subprocess
from typing import Dict

# the flags that decide which kernels torch's CPU build runs (AVX-512, its BF16 / FP16 parts, AMX)
FLAGS = ("avx2", "avx512f", "avx512_bf16", "avx512_fp16", "amx_bf16", "amx_tile")


def lscpu() -> Dict[str, str]:
    """``lscpu``'s fields ({} where it does not run)."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {}
    return {k.strip(): v.strip() for k, _, v in (line.partition(":") for line in out.splitlines()) if v}


def cpu_model() -> str:
    """``lscpu``'s model name (the platform's processor string where lscpu is missing)."""
    return lscpu().get("Model name") or platform.processor() or "unknown"


def machine_line() -> str:
    """E.g. ``Intel(R) Xeon(R) Processor, 2 CPUs, avx2 avx512f avx512_bf16 -avx512_fp16 ..., torch 2.13.0``."""
    info = lscpu()
    have = set(info.get("Flags", "").split())
    flags = " ".join(f if f in have else f"-{f}" for f in FLAGS) if have else "flags unknown"
    try:
        import torch

        version = torch.__version__
    except ImportError:
        version = "not installed"
    cpus = info.get("CPU(s)") or str(os.cpu_count())
    return f"{cpu_model()}, {cpus} CPUs, {flags}, torch {version}"


if __name__ == "__main__":
    print(machine_line())
