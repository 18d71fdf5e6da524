"""Analyses: metrics, experiment runners and reports over sessions and maps."""
