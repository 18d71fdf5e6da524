"""Session format v1: one MCAP file of ROS 2 CDR messages (see docs/session-format.md)."""

from recorders.session.info import FORMAT_VERSION, SessionInfo
from recorders.session.reader import SessionReader
from recorders.session.writer import SessionWriter

__all__ = ["FORMAT_VERSION", "SessionInfo", "SessionReader", "SessionWriter"]
