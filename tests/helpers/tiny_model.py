"""A model small enough to train for a few steps inside a test."""

TINY = {"encoder_width": 8, "latent_dim": 8, "mlp_width": 16, "feature_dim": 4, "pe_bands": 2,
        "height_pe_bands": 2, "train_samples": 6, "eval_samples": 8, "eval_fine_samples": 4}
