"""Run under torchrun by tests: a few data-parallel steps of a tiny model (gloo on CPU)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.helpers.tiny_model import TINY  # noqa: E402
from workbench.rnrmap.training import TrainConfig, train_autoencoder  # noqa: E402

out, session = Path(sys.argv[1]), Path(sys.argv[2])
train_autoencoder(TrainConfig((session,), out, "rnrmap++", steps=3, every=2, threads=1, rerun=False,
                              model_overrides=TINY, checkpoint_every=100))
