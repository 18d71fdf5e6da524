"""The map file (.rnrmap): M, N, the grid and its origin, occupancy, and where it came from.

A safetensors file whose metadata holds `rnrnav.map` = JSON {format, variant, model_sha256, model_config,
origin, cell_m, size, pose_source, session, frames, occupancy: {origin, resolution_m}}.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, safe_open, save_file

from recorders.errors import UserInputError, require_file
from recorders.file_modes import honour_umask
from workbench.rnrmap.config import GridConfig
from workbench.rnrmap.registration import MapFrame

FORMAT = "rnrnav.map/1"
OCC_UNKNOWN, OCC_FREE, OCC_OCCUPIED = 0, 1, 2


@dataclass
class RNRMap:
    """M (D, U, V) mask-weighted latent codes, N (U, V) weights, occupancy (Y, X) uint8."""

    M: torch.Tensor
    N: torch.Tensor
    frame: MapFrame
    occupancy: torch.Tensor
    occupancy_origin: tuple[float, float]
    occupancy_resolution_m: float
    info: dict[str, Any]

    @property
    def S(self) -> torch.Tensor:
        return self.M * self.N[None]

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        meta = {**self.info, "format": FORMAT, "origin": [self.frame.origin_x, self.frame.origin_y],
                "cell_m": self.frame.grid.cell_m, "size": [self.frame.grid.size_u, self.frame.grid.size_v],
                "occupancy": {"origin": list(self.occupancy_origin), "resolution_m": self.occupancy_resolution_m}}
        tmp = p.with_name(p.name + ".partial")
        save_file({"M": self.M.contiguous().float(), "N": self.N.contiguous().float(),
                   "occupancy": self.occupancy.contiguous()}, str(tmp), metadata={"rnrnav.map": json.dumps(meta)})
        honour_umask(tmp)
        tmp.replace(p)
        return p

    @classmethod
    def load(cls, path: str | Path, expect_model_sha256: str | None = None) -> "RNRMap":
        p = require_file(path, "map file")
        try:
            with safe_open(str(p), framework="pt") as f:
                raw = (f.metadata() or {}).get("rnrnav.map")
            tensors = load_file(str(p))
        except (SafetensorError, OSError, ValueError) as exc:
            raise UserInputError(p, f"not a readable map file ({exc})") from None
        if raw is None:
            raise UserInputError(p, "not an rnrnav map (no rnrnav.map metadata)")
        try:
            meta = json.loads(raw)
        except json.JSONDecodeError:
            raise UserInputError(p, "map metadata is not valid JSON") from None
        if meta.get("format") != FORMAT:
            raise UserInputError(p, f"unknown map format {meta.get('format')!r} (this rnrnav reads {FORMAT})")
        if expect_model_sha256 is not None and meta.get("model_sha256") != expect_model_sha256:
            raise UserInputError(p, f"map was built by another model ({str(meta.get('model_sha256'))[:12]}, variant "
                                 f"{meta.get('variant')!r}); use the checkpoint it was built with")
        for key in ("M", "N", "occupancy"):
            if key not in tensors:
                raise UserInputError(p, f"map file lacks tensor {key!r}")
        grid = GridConfig(int(meta["size"][0]), int(meta["size"][1]), float(meta["cell_m"]))
        if tuple(tensors["M"].shape[1:]) != (grid.size_u, grid.size_v):
            raise UserInputError(p, f"map tensor shape {tuple(tensors['M'].shape)} does not match its grid {meta['size']}")
        occ = meta["occupancy"]
        return cls(tensors["M"], tensors["N"], MapFrame(float(meta["origin"][0]), float(meta["origin"][1]), grid),
                   tensors["occupancy"], (float(occ["origin"][0]), float(occ["origin"][1])), float(occ["resolution_m"]),
                   {k: v for k, v in meta.items() if k not in ("format", "origin", "cell_m", "size", "occupancy")})
