"""Workbench: RNR-Map++ (encoder, registration, renderer), localization and navigation."""
