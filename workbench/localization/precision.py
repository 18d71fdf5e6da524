"""The float format the query's networks (F_q, and the encoder on the frame) run in while localizing. F_q on a
step's 36 rotated queries is most of a tracking step; in bfloat16 it takes half the time where the CPU multiplies
bfloat16 natively (AVX512-BF16 or AMX), and the heatmap's logits move by a few hundredths (docs/localization.md,
"bfloat16 queries"). Elsewhere oneDNN emulates bfloat16 slower than float32, so `auto` keeps float32 there."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the CLI's parser reads PRECISIONS without importing torch
    import torch

PRECISIONS = ("auto", "float32", "bfloat16")
NATIVE_BF16_FLAGS = ("avx512_bf16", "amx_bf16")


def cpu_has_native_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether this CPU's flags (Linux's /proc/cpuinfo) name a bfloat16 dot-product instruction."""
    try:
        text = cpuinfo.read_text(errors="replace")
    except OSError:
        return False
    flags = {f for line in text.splitlines() if line.startswith("flags") for f in line.split(":", 1)[-1].split()}
    return any(f in flags for f in NATIVE_BF16_FLAGS)


def dtype_name(dtype: torch.dtype) -> str:
    """'bfloat16' or 'float32', as metrics.json and the benchmarks name the format."""
    return str(dtype).removeprefix("torch.")


def query_dtype(precision: str) -> torch.dtype:
    """`auto`: bfloat16 where native (cpu_has_native_bf16), float32 otherwise; or the format named."""
    import torch

    if precision not in PRECISIONS:
        raise ValueError(f"query precision is one of {', '.join(PRECISIONS)}, not {precision!r}")
    if precision == "auto":
        return torch.bfloat16 if cpu_has_native_bf16() else torch.float32
    return torch.bfloat16 if precision == "bfloat16" else torch.float32
