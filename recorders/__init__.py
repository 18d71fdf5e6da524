"""Recorders: everything that produces a session (sources, the session format, recovery)."""

__version__ = "0.1.0"
