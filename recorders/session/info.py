"""SessionInfo: the typed header of a session, stored as the MCAP metadata record `rnrnav.session`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone

from recorders import __version__
from recorders.errors import UserInputError

FORMAT_VERSION = 1
SUPPORTED_VERSIONS = (1,)
SOURCE_KINDS = ("tum", "7scenes", "scannet", "bag", "sim", "kinect", "synthetic", "merged")
# Made from inputs that still exist (a data set, a bag, a seeded simulation): an unfinished file of
# these can be made again, while a live recording's (kinect, synthetic) cannot.
OFFLINE_SOURCE_KINDS = ("tum", "7scenes", "scannet", "bag", "sim", "merged")
DEPTH_UNITS = "millimetres"


@dataclass(frozen=True)
class SessionInfo:
    """What a session is and where it came from; validates itself on construction."""

    source_kind: str
    robot: str = "none"  # "jackal", "handheld", ... free text but non-empty
    camera_model: str = "pinhole"  # e.g. "kinect_v1", "tum_fr3"
    depth_units: str = DEPTH_UNITS
    format_version: int = FORMAT_VERSION
    created_at: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))
    tool_version: str = __version__
    source: str = ""  # the imported path or device, for provenance
    description: str = ""

    def __post_init__(self) -> None:
        problems = self.problems()
        if problems:
            raise ValueError("; ".join(problems))

    def problems(self) -> list[str]:
        out = []
        if self.format_version not in SUPPORTED_VERSIONS:
            out.append(
                f"session format version {self.format_version} is not supported by rnrnav {__version__} "
                f"(it reads versions {', '.join(map(str, SUPPORTED_VERSIONS))})"
            )
        if self.source_kind not in SOURCE_KINDS:
            out.append(f"unknown source kind {self.source_kind!r}")
        if self.depth_units != DEPTH_UNITS:
            out.append(f"depth units must be {DEPTH_UNITS!r}, got {self.depth_units!r}")
        if not self.robot or not self.camera_model:
            out.append("robot and camera_model must not be empty")
        try:
            datetime.fromisoformat(self.created_at)
        except ValueError:
            out.append(f"created_at {self.created_at!r} is not an ISO 8601 time")
        return out

    def to_metadata(self) -> dict[str, str]:
        return {k: str(v) for k, v in asdict(self).items()}

    @classmethod
    def from_metadata(cls, data: dict[str, str], path: str = "") -> "SessionInfo":
        """Parse and validate the metadata record; any problem is a UserInputError naming `path`."""
        known = {f for f in cls.__dataclass_fields__}
        try:
            version = int(data.get("format_version", ""))
        except ValueError:
            raise UserInputError(path, f"session header has no valid format_version ({data.get('format_version')!r})") from None
        if version not in SUPPORTED_VERSIONS:
            raise UserInputError(
                path,
                f"session format version {version} is not supported by rnrnav {__version__} "
                f"(it reads versions {', '.join(map(str, SUPPORTED_VERSIONS))}); upgrade rnrnav",
            )
        if "source_kind" not in data:
            raise UserInputError(path, "session header lacks source_kind")
        kwargs = {k: v for k, v in data.items() if k in known}
        kwargs["format_version"] = version
        try:
            return cls(**kwargs)
        except ValueError as exc:
            raise UserInputError(path, f"invalid session header: {exc}") from None
