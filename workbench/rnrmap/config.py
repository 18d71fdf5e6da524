"""Model configuration. A variant (rnrmap, weight, pe, rnrmap++) is a config, not a copy of the model."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from typing import Any

# The variants of Table I, defined once: name -> (label, uses the weight term of eq. 4, uses the PE of eq. 5)
VARIANT_TABLE: dict[str, tuple[str, bool, bool]] = {
    "rnrmap": ("RNR-Map", False, False),
    "weight": ("+Weight", True, False),
    "pe": ("+PE", False, True),
    "rnrmap++": ("RNR-Map++", True, True),
}
VARIANTS = tuple(VARIANT_TABLE)
STANDARD_FOCAL_PX = 128.0  # section IV-A-3: every input is resized so that fx = fy = 128


@dataclass(frozen=True)
class GridConfig:
    """The bird's-eye grid: U x V cells of `cell_m` (defaults: 128 x 128 x 0.25 m = 32 x 32 m)."""

    size_u: int = 128
    size_v: int = 128
    cell_m: float = 0.25


@dataclass(frozen=True)
class ModelConfig:
    """Every width and sampling choice of RNR-Map++; `weighted` and `positional_encoding` pick the variant."""

    variant: str = "rnrmap++"
    weighted: bool = True  # eq. 4: softmax pixel weights from the encoder's extra channel B_t
    positional_encoding: bool = True  # eq. 5/6: gamma(q) of each pixel's world position into the encoder
    pe_bands: int = 6  # L in eq. 5
    latent_dim: int = 32  # D
    encoder_width: int = 48
    grid: GridConfig = field(default_factory=GridConfig)
    feature_dim: int = 16  # volume-rendered feature channels fed to the 2-D network
    mlp_width: int = 64
    render_width: int = 48  # channels of the 2-D network from rendered features to RGB
    height_pe_bands: int = 6  # encoding of the sample height in the decoder MLP
    near_m: float = 0.1
    far_m: float = 6.0
    train_samples: int = 16  # per ray: half around the observed depth, half stratified over [near, far]
    eval_samples: int = 32  # per ray at render time: stratified, then `eval_fine_samples` by importance
    eval_fine_samples: int = 16

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; expected one of {', '.join(VARIANTS)}")

    @classmethod
    def for_variant(cls, variant: str, **overrides: Any) -> "ModelConfig":
        if variant not in VARIANT_TABLE:
            raise ValueError(f"unknown variant {variant!r}; expected one of {', '.join(VARIANTS)}")
        _, weighted, pe = VARIANT_TABLE[variant]
        return cls(variant=variant, weighted=weighted, positional_encoding=pe, **overrides)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ModelConfig":
        data = dict(data)
        grid = GridConfig(**data.pop("grid", {}))
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown model config keys: {', '.join(sorted(unknown))}")
        return cls(grid=grid, **data)

    def with_grid(self, grid: GridConfig) -> "ModelConfig":
        return replace(self, grid=grid)
