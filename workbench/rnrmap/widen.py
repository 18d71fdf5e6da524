"""Function-preserving widening of a trained checkpoint (Net2Net-style): more hidden units in the decoder's
MLP and 2-D network, initialised so the widened model renders exactly what the old one did.

Why: a longer training run can then start from everything the narrower model learned instead of from
scratch. New units get small random input weights and zero output weights; new units never feed old ones.
"""

from __future__ import annotations

from dataclasses import replace

import torch
from torch import nn

from workbench.rnrmap.model import RNRMapModel


def _grow(new: torch.Tensor, old: torch.Tensor, zero_cols_from: int | None) -> torch.Tensor:
    """`new` (random init of the wide layer) with the old block copied into its top-left corner and,
    when `zero_cols_from` is given, the new inputs of old units zeroed."""
    out = new.detach().clone()
    idx = tuple(slice(0, n) for n in old.shape)
    out[idx] = old
    if zero_cols_from is not None and out.dim() >= 2:
        out[: old.shape[0], zero_cols_from:] = 0
    return out


def widen(model: RNRMapModel, mlp_width: int, render_width: int, seed: int = 0) -> RNRMapModel:
    """A copy of `model` with the decoder MLP `mlp_width` and the 2-D network `render_width` wide."""
    c = model.config
    if mlp_width < c.mlp_width or render_width < c.render_width:
        raise ValueError("widen only grows layers")
    with torch.random.fork_rng(devices=[]):  # new units' init is seeded here without touching the caller's stream
        torch.manual_seed(seed)
        wide = RNRMapModel(replace(c, mlp_width=mlp_width, render_width=render_width))
    old_state = model.state_dict()
    state = wide.state_dict()
    for name, seq in (("decoder.mlp", wide.decoder.mlp), ("decoder.to_rgb", wide.decoder.to_rgb)):
        layers = [(i, m) for i, m in enumerate(seq) if isinstance(m, (nn.Linear, nn.Conv2d))]
        for k, (i, _) in enumerate(layers):
            w_key, b_key = f"{name}.{i}.weight", f"{name}.{i}.bias"
            w_old, b_old = old_state[w_key], old_state[b_key]
            first, last = k == 0, k == len(layers) - 1
            w = _grow(state[w_key], w_old, None if first else w_old.shape[1])
            if last:  # the outputs keep their meaning: new hidden units contribute nothing yet
                w = torch.zeros_like(w)
                w[: w_old.shape[0], : w_old.shape[1]] = w_old
            state[w_key] = w
            state[b_key] = _grow(state[b_key], b_old, None)
    for key, value in old_state.items():
        if not key.startswith(("decoder.mlp", "decoder.to_rgb")):
            state[key] = value
    wide.load_state_dict(state)
    return wide

