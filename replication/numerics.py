"""The numeric platform: what decides how this machine rounds a run's floating-point work.

A run is byte-identical only on the same numeric platform (same code, seed and thread count
given). Its parts: the architecture; the CPU vendor and model; torch's CPU kernel capability (the
instruction set ATen dispatches to: DEFAULT, AVX2, AVX512, ...); the BLAS and its version; any
``MKL_CBWR`` or ``ATEN_CPU_CAPABILITY`` override in the environment; the torch and numpy versions;
and the thread count of torch's intra-op pool. ``describe()`` gives them as a dict, ``platform_id``
names it in one readable, stable string (the key of data/certified.json's per-platform records and
of the per-platform test fixtures).
"""

from __future__ import annotations

import os
import platform
import re
from functools import lru_cache
from pathlib import Path

from replication.provenance import cpu_model

OVERRIDES = ("MKL_CBWR", "ATEN_CPU_CAPABILITY")
"""Environment variables that change which kernels run (MKL's code path, ATen's instruction set)."""


def cpu_vendor() -> str:
    """The CPU vendor as the kernel reports it (x86: GenuineIntel, AuthenticAMD; arm64: the
    implementer code), or platform.processor() where /proc/cpuinfo is unreadable."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown"
    for key in ("vendor_id", "CPU implementer"):
        m = re.search(rf"^{key}\s*:\s*(.+)$", text, re.M)
        if m:
            return m.group(1).strip()
    return platform.processor() or "unknown"


@lru_cache(maxsize=1)
def _blas() -> str:
    import torch

    show = torch.__config__.show()
    m = re.search(r"Math Kernel Library Version ([0-9.]+)", show)
    if m:
        return f"mkl-{m.group(1)}"
    m = re.search(r"BLAS_INFO=(\w+)", show)
    return m.group(1) if m else "unknown"


def describe(threads: int | None = None) -> dict:
    """The numeric platform of this process (see the module docstring). ``threads``: the intra-op
    thread count runs use (default: replication.learner.THREADS)."""
    import numpy
    import torch


    if threads is None:
        from replication.learner import THREADS as threads
    return {
        "arch": platform.machine(),
        "cpu_vendor": cpu_vendor(),
        "cpu_model": cpu_model(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "blas": _blas(),
        "overrides": {k: os.environ[k] for k in OVERRIDES if os.environ.get(k)},
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "threads": int(threads),
    }


_VENDOR_NAMES = {"GenuineIntel": "Intel", "AuthenticAMD": "AMD", "0x41": "Arm", "0x61": "Apple"}
"""CPU vendor as /proc/cpuinfo reports it -> its name (lower case in platform ids)."""
_VENDORS = {k: v.lower() for k, v in _VENDOR_NAMES.items()}


def platform_id(p: dict | None = None) -> str:
    """A readable, stable name of a numeric platform, e.g.
    ``x86_64-intel-avx512-mkl_2024.2-torch2.13.0-numpy2.4.6-t1``: architecture, vendor, kernel
    capability, BLAS, overrides (``cbwr_avx2``, ``aten_avx2``), torch, numpy, threads. The CPU
    model is recorded (``describe``) but not part of the name: virtual machines report one CPU
    under several model strings, and the kernels are chosen by the capability and the BLAS's code
    path, which the name holds."""
    p = p or describe()
    vendor = _VENDORS.get(p["cpu_vendor"], re.sub(r"[^a-z0-9]+", "", p["cpu_vendor"].lower()) or "unknown")
    parts = [p["arch"], vendor, p["torch_cpu_capability"].lower(), p["blas"].lower()]
    parts += [f"{'cbwr' if k == 'MKL_CBWR' else 'aten'}_{v.lower()}" for k, v in sorted(p["overrides"].items())]
    parts += [f"torch{p['torch'].split('+')[0]}", f"numpy{p['numpy']}", f"t{p['threads']}"]
    return "-".join(re.sub(r"[^A-Za-z0-9._]+", "_", x) for x in parts)


def short_label(p: dict) -> str:
    """A few words for tables: vendor and kernel capability, and any override, e.g. "Intel AVX512",
    "AMD AVX2", "Intel AVX2 (MKL_CBWR=AVX2)"."""
    label = f"{_VENDOR_NAMES.get(p.get('cpu_vendor'), p.get('cpu_vendor') or 'unknown')} {p.get('torch_cpu_capability', '?')}"
    over = p.get("overrides") or {}
    return label + (f" ({', '.join(f'{k}={v}' for k, v in sorted(over.items()))})" if over else "")
