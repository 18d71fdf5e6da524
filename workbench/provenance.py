"""Where a figure came from: the machine a run ran on and the identity of the checkpoints it used, written
into every run's metrics.json so that a report months later can say which weights on which hardware."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any


def machine() -> dict[str, Any]:
    """The hardware and software a run ran on (no host name: reports get shared)."""
    import torch

    cuda = torch.cuda.is_available()
    return {"platform": platform.platform(), "processor": platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
            "gpu": torch.cuda.get_device_name(0) if cuda else None}


def checkpoint_identity(directory: str | Path) -> dict[str, Any]:
    """A checkpoint directory's name, kind and sha256 (from its manifest; None where it has none)."""
    d = Path(directory)
    for manifest, kind in (("checkpoint.json", "autoencoder"), ("localizer.json", "localizer")):
        try:
            data = json.loads((d / manifest).read_text())
        except (OSError, json.JSONDecodeError):
            continue
        return {"path": str(d), "kind": kind, "variant": data.get("config", {}).get("variant"),
                "sha256": data.get("sha256")}
    return {"path": str(d), "kind": None, "variant": None, "sha256": None}
