"""Checkpoints: weights as safetensors, the config as JSON, a sha256 checked on load.

A checkpoint directory holds `model.safetensors` and `checkpoint.json`:
{"format": "rnrnav.rnrmap/1", "config": {...ModelConfig...}, "sha256": "<of model.safetensors>", "meta": {...}}.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from safetensors.torch import load_file, save_file

from recorders.errors import UserInputError
from recorders.file_modes import honour_umask
from workbench.rnrmap.config import ModelConfig
from workbench.rnrmap.model import RNRMapModel

FORMAT = "rnrnav.rnrmap/1"
WEIGHTS = "model.safetensors"
MANIFEST = "checkpoint.json"
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "checkpoints"


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def shipped(variant: str) -> Path:
    """The checkpoint shipped in the repository for a variant."""
    return SHIPPED_DIR / variant.replace("+", "p")


def write_checkpoint(module: Any, directory: str | Path, weights: str, manifest_name: str,
                     manifest: dict[str, Any]) -> Path:
    """Weights (written as .partial, renamed when complete, honouring the umask), then the JSON manifest
    with their sha256 added; shared by model and localizer checkpoints."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / (weights + ".partial")
    save_file({k: v.detach().contiguous().cpu() for k, v in module.state_dict().items()}, str(tmp))
    honour_umask(tmp)
    tmp.replace(d / weights)
    manifest = {**manifest, "sha256": sha256_of(d / weights)}
    (d / manifest_name).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return d


def save_checkpoint(model: RNRMapModel, directory: str | Path, meta: dict[str, Any] | None = None) -> Path:
    return write_checkpoint(model, directory, WEIGHTS, MANIFEST, {
        "format": FORMAT, "config": json.loads(model.config.to_json()), "meta": meta or {}})


def read_json_manifest(directory: str | Path, name: str, fmt: str, what: str) -> dict[str, Any]:
    """The JSON manifest `name` of a checkpoint directory with its format checked; UserInputErrors otherwise."""
    d = Path(directory)
    if d.is_file() and d.name == name:
        d = d.parent
    if not d.exists():
        raise UserInputError(d, "no such checkpoint directory")
    path = d / name
    if not path.is_file():
        raise UserInputError(d, f"not {what} (no {name})")
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserInputError(path, f"is not valid JSON ({exc})") from None
    if manifest.get("format") != fmt:
        raise UserInputError(path, f"unknown checkpoint format {manifest.get('format')!r} (expected {fmt})")
    return manifest


def read_manifest(directory: str | Path) -> dict[str, Any]:
    return read_json_manifest(directory, MANIFEST, FORMAT, "an rnrnav checkpoint")


def load_checkpoint(directory: str | Path, expect_variant: str | None = None) -> tuple[RNRMapModel, dict[str, Any]]:
    """The model of a checkpoint directory; wrong variant, corrupt or foreign files are UserInputErrors."""
    d = Path(directory)
    manifest = read_manifest(d)
    try:
        config = ModelConfig.from_dict(manifest["config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise UserInputError(d / MANIFEST, f"invalid model config ({exc})") from None
    if expect_variant is not None and config.variant != expect_variant:
        raise UserInputError(d, f"checkpoint is variant {config.variant!r}, expected {expect_variant!r}")
    weights = d / WEIGHTS
    if not weights.is_file():
        raise UserInputError(d, f"checkpoint has no {WEIGHTS}")
    if sha256_of(weights) != manifest.get("sha256"):
        raise UserInputError(weights, "sha256 does not match checkpoint.json: the weights are corrupt or were replaced")
    try:
        state = load_file(str(weights))
    except Exception as exc:  # noqa: BLE001 - safetensors raises several types for damaged files
        raise UserInputError(weights, f"cannot read weights ({exc})") from None
    model = RNRMapModel(config)
    if state and all(k.startswith("module.") for k in state):  # saved from inside DistributedDataParallel
        state = {k[len("module."):]: v for k, v in state.items()}
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise UserInputError(weights, f"weights do not fit the model config ({str(exc).splitlines()[0]})") from None
    model.eval()
    return model, manifest


def model_hash(manifest: dict[str, Any]) -> str:
    return str(manifest.get("sha256", ""))

