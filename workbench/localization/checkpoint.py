"""Localizer checkpoints: weights as safetensors, `localizer.json` with the config, the sha256 of the
weights and the encoder they were trained on (a localizer reads one encoder's codes, no other's)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from safetensors.torch import load_file, save_file

from recorders.errors import UserInputError
from recorders.file_modes import honour_umask
from workbench.rnrmap.checkpoint import SHIPPED_DIR, read_json_manifest, sha256_of
from workbench.localization.network import LocalizerConfig, LocalizerNet

FORMAT = "rnrnav.localizer/1"
WEIGHTS = "localizer.safetensors"
MANIFEST = "localizer.json"


def shipped_localizer(variant: str) -> Path:
    """The localizer shipped for an encoder variant (rnrmap or rnrmap++)."""
    return SHIPPED_DIR / "localizer" / variant.replace("+", "p")


def save_localizer(net: LocalizerNet, directory: str | Path, encoder: dict[str, str], meta: dict[str, Any]) -> Path:
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / (WEIGHTS + ".partial")
    save_file({k: v.detach().contiguous().cpu() for k, v in net.state_dict().items()}, str(tmp))
    honour_umask(tmp)
    tmp.replace(d / WEIGHTS)
    manifest = {"format": FORMAT, "config": json.loads(net.config.to_json()), "sha256": sha256_of(d / WEIGHTS),
                "encoder": encoder, "meta": meta}
    (d / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return d


def load_localizer(directory: str | Path) -> tuple[LocalizerNet, dict[str, Any]]:
    """The network and manifest; missing, corrupt or foreign files are one-line UserInputErrors."""
    d = Path(directory)
    manifest = read_json_manifest(d, MANIFEST, FORMAT, "a localizer checkpoint")
    weights = d / WEIGHTS
    if not weights.is_file() or sha256_of(weights) != manifest.get("sha256"):
        raise UserInputError(weights, "missing, or its sha256 does not match localizer.json (corrupt or replaced)")
    try:
        net = LocalizerNet(LocalizerConfig.from_dict(manifest["config"]))
        net.load_state_dict(load_file(str(weights)))
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise UserInputError(weights, f"does not fit its config ({str(exc).splitlines()[0][:120]})") from None
    net.eval()
    return net, manifest
