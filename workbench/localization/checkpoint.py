"""Localizer checkpoints: weights as safetensors, `localizer.json` with the config, the sha256 of the
weights and the encoder they were trained on (a localizer reads one encoder's codes, no other's)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from safetensors.torch import load_file

from recorders.errors import UserInputError
from workbench.rnrmap.checkpoint import SHIPPED_DIR, read_json_manifest, sha256_of, write_checkpoint
from workbench.localization.network import LocalizerConfig, LocalizerNet

FORMAT = "rnrnav.localizer/1"
WEIGHTS = "localizer.safetensors"
MANIFEST = "localizer.json"


def shipped_localizer(variant: str) -> Path:
    """The localizer shipped for an encoder variant (rnrmap or rnrmap++)."""
    return SHIPPED_DIR / "localizer" / variant.replace("+", "p")


def save_localizer(net: LocalizerNet, directory: str | Path, encoder: dict[str, str], meta: dict[str, Any]) -> Path:
    return write_checkpoint(net, directory, WEIGHTS, MANIFEST, {
        "format": FORMAT, "config": json.loads(net.config.to_json()), "encoder": encoder, "meta": meta})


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
