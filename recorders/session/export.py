"""`rnrnav export`: a session back out as the files other tools read.

- a TUM trajectory of any pose source, or of the wheel odometry (what evo and the TUM scripts read);
- a TUM RGB-D folder (rgb/, depth/, rgb.txt, depth.txt, associations.txt, groundtruth.txt) that
  `rnrnav import tum` and other RGB-D tools read: colour bytes exactly as stored (no second lossy
  encoding), depth as 16-bit PNG at TUM's 5000 per metre, so an import of the export gives the same
  frames and poses back;
- a fakenect dump (`import fakenect`, `record kinect --replay`): the documented way to try the
  recorder without a Kinect. Depth goes back through the Kinect's disparity and registration, so
  that one is not lossless.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import cv2
import numpy as np

from recorders.errors import UserInputError
from recorders.session import codec, topics
from recorders.session.reader import FrameConfig, SessionReader, depth_to_metres
from recorders.sources.text_formats import format_stamp, write_tum_trajectory
from recorders.sources.tum import TUM_CAMERAS, TUM_DEPTH_UNITS_PER_M

ODOMETRY_SOURCES = ("/odom", "odom")
TUM_NAMES = {"fr1": "freiburg1", "fr2": "freiburg2", "fr3": "freiburg3"}
DEVICE_TICKS_PER_US = 60  # the Kinect's timestamp counter runs at 60 MHz


@dataclass(frozen=True)
class ExportConfig:
    session: Path
    tum: tuple[str, Path] | None = None  # (pose source, or /odom; the TUM file to write)
    frames: Path | None = None  # a TUM RGB-D folder
    fakenect: Path | None = None  # a fakenect-record dump folder
    overwrite: bool = False


@dataclass
class ExportResult:
    written: dict[str, str] = field(default_factory=dict)  # what -> path
    counts: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"written": dict(self.written), "counts": dict(self.counts), "notes": list(self.notes)}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def to_text(self) -> str:
        lines = [f"wrote {what}: {path}" for what, path in self.written.items()]
        lines += [f"  {name}: {n}" for name, n in self.counts.items()]
        return "\n".join(lines + [f"note: {n}" for n in self.notes])


def export_session(config: ExportConfig) -> ExportResult:
    if config.tum is None and config.frames is None and config.fakenect is None:
        raise UserInputError(None, "nothing to export: give --tum SOURCE FILE, --frames DIR and/or --fakenect DIR")
    result = ExportResult()
    if config.tum is not None:
        _check_file_target(config.tum[1], config.overwrite)
    for folder in (config.frames, config.fakenect):
        if folder is not None:
            _check_dir_target(folder, config.overwrite)
    with SessionReader(config.session) as reader:
        if config.tum is not None:
            export_tum(reader, config.tum[0], Path(config.tum[1]), result)
        if config.frames is not None:
            export_frames(reader, Path(config.frames), result)
        if config.fakenect is not None:
            export_fakenect(reader, Path(config.fakenect), result)
    return result


def _check_file_target(path: Path, overwrite: bool) -> None:
    if Path(path).is_dir():
        raise UserInputError(path, "is a directory; give a file name for the TUM trajectory")
    if Path(path).exists() and not overwrite:
        raise UserInputError(path, "already exists (pass --force to overwrite it)")


def _check_dir_target(folder: Path, overwrite: bool) -> None:
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UserInputError(folder, "exists and is not a directory")
    if folder.is_dir() and any(folder.iterdir()) and not overwrite:
        raise UserInputError(folder, "is not empty (pass --force to write into it)")


# --- trajectories ---------------------------------------------------------------------------------

def export_tum(reader: SessionReader, source: str, out: Path, result: ExportResult) -> None:
    """One pose source (camera-to-world) or the odometry (odom -> base_link) as a TUM trajectory."""
    if source in ODOMETRY_SOURCES:
        traj = reader.odometry()
        if traj is None:
            raise UserInputError(reader.path, f"has no {topics.ODOM} to export")
        comment = f"wheel odometry {topics.ODOM_FRAME} -> {topics.BASE_FRAME} (the robot, not the camera) of {reader.path.name}"
    else:
        traj = reader.trajectory(source)
        comment = f"pose source {source} of {reader.path.name}: camera-to-world ({topics.CAMERA_FRAME} in {topics.WORLD_FRAME})"
    write_tum_trajectory(out, traj, comment + ", written by rnrnav export")
    result.written[f"TUM trajectory ({source})"] = str(out)
    result.counts[f"{source} poses"] = len(traj)


# --- frames ---------------------------------------------------------------------------------------

def _images(reader: SessionReader) -> Iterator[tuple[str, int, Any]]:
    """(topic, stamp_ns, decoded message) of colour and depth, in log-time order (the order of their stamps)."""
    for topic, stamp, data in reader.messages([topics.COLOR, topics.DEPTH]):
        yield topic, stamp, codec.deserialize(data, topics.TYPES[topic])


def _depth_mm(reader: SessionReader, msg: Any) -> np.ndarray:
    return np.rint(depth_to_metres(msg, reader.path) * 1000.0).clip(0, 65535).astype(np.uint16)


def _tum_camera_name(reader: SessionReader) -> str | None:
    """fr1/fr2/fr3 when the session's intrinsics are a TUM camera's (import tum then picks them again)."""
    infos = reader.camera_infos()
    if not infos:
        return None
    K = infos[0].K
    for name, ((fx, fy, cx, cy), _) in TUM_CAMERAS.items():
        if np.allclose([K[0, 0], K[1, 1], K[0, 2], K[1, 2]], [fx, fy, cx, cy], atol=1e-6):
            return name
    return None


def export_frames(reader: SessionReader, folder: Path, result: ExportResult) -> None:
    """Every colour and depth message as a TUM RGB-D folder, plus associations.txt and the trajectories."""
    if topics.COLOR not in reader.topic_types or topics.DEPTH not in reader.topic_types:
        raise UserInputError(reader.path, "has no colour and depth images to export (an odometry-only session?)")
    (folder / "rgb").mkdir(parents=True, exist_ok=True)
    (folder / "depth").mkdir(parents=True, exist_ok=True)
    names: dict[str, list[tuple[int, str]]] = {topics.COLOR: [], topics.DEPTH: []}
    clipped = 0
    for topic, stamp, msg in _images(reader):
        listed = names[topic]
        if topic == topics.COLOR:
            ext = "png" if "png" in str(msg.format).lower() else "jpg"
            name = _unique(f"rgb/{format_stamp(stamp)}", ext, listed)
            (folder / name).write_bytes(bytes(msg.data))  # the stored bytes: no second encoding
        else:
            mm = _depth_mm(reader, msg)
            scaled = mm.astype(np.uint32) * int(TUM_DEPTH_UNITS_PER_M / 1000)
            clipped += int((scaled > 65535).sum())
            name = _unique(f"depth/{format_stamp(stamp)}", "png", listed)
            if not cv2.imwrite(str(folder / name), scaled.clip(0, 65535).astype(np.uint16)):
                raise UserInputError(folder / name, "could not be written")
        listed.append((stamp, name))
    camera = _tum_camera_name(reader)
    where = f"exported by rnrnav export from {reader.info.source_kind} session {reader.path.name}"
    camera_note = f" ({TUM_NAMES[camera]} camera)" if camera else ""
    _write_list(folder / "rgb.txt", f"color images{camera_note}", where, names[topics.COLOR])
    _write_list(folder / "depth.txt", "depth maps, 16-bit PNG, 5000 per metre, registered to colour", where,
                names[topics.DEPTH])
    assoc = reader.associate(FrameConfig(pose_source="none"))
    lines = [f"{format_stamp(names[topics.COLOR][i][0])} {names[topics.COLOR][i][1]} "
             f"{format_stamp(names[topics.DEPTH][j][0])} {names[topics.DEPTH][j][1]}" for i, j in assoc.frames]
    (folder / "associations.txt").write_text("".join(line + "\n" for line in lines))
    for source in reader.pose_sources():
        name = "groundtruth.txt" if source == topics.GROUND_TRUTH_SOURCE else f"poses_{source}.txt"
        write_tum_trajectory(folder / name, reader.trajectory(source), f"pose source {source}, camera-to-world, {where}")
    result.written["TUM RGB-D folder"] = str(folder)
    result.counts.update({"colour images": len(names[topics.COLOR]), "depth images": len(names[topics.DEPTH]),
                          "associated pairs": len(assoc.frames)})
    if clipped:
        result.notes.append(f"{clipped} depth pixels beyond 13.1 m do not fit TUM's 5000 per metre and were clipped")
    if camera is None:
        K = reader.camera_infos()[0].K if reader.camera_infos() else None
        if K is not None:
            result.notes.append(f"the intrinsics are not a TUM camera's: import it back with `rnrnav import tum "
                                f"{folder} --intrinsics {K[0, 0]:g},{K[1, 1]:g},{K[0, 2]:g},{K[1, 2]:g}`")


def _unique(stem: str, ext: str, listed: list[tuple[int, str]]) -> str:
    """A repeated stamp (bags can repeat one) must not overwrite the earlier image: NAME_1, NAME_2, ..."""
    taken = sum(1 for _, n in listed[-8:] if n.rsplit(".", 1)[0].split("_")[0] == stem)
    return f"{stem}.{ext}" if taken == 0 else f"{stem}_{taken}.{ext}"


def _write_list(path: Path, what: str, where: str, entries: list[tuple[int, str]]) -> None:
    lines = [f"# {what}", f"# {where}", "# timestamp filename"]
    lines += [f"{format_stamp(stamp)} {name}" for stamp, name in entries]
    path.write_text("\n".join(lines) + "\n")


# --- fakenect -------------------------------------------------------------------------------------

def export_fakenect(reader: SessionReader, folder: Path, result: ExportResult) -> None:
    """A fakenect-record dump: colour as RGB PPM, depth taken back to raw IR disparity (inverse registration)."""
    from recorders.kinect.calibration import HEIGHT, WIDTH, KinectCalibration, unregister_depth
    from recorders.kinect.fakenect_dump import write_dump

    infos = reader.camera_infos()
    if not infos or (infos[0].width, infos[0].height) != (WIDTH, HEIGHT):
        size = f"{infos[0].width}x{infos[0].height}" if infos else "without camera_info"
        raise UserInputError(reader.path, f"is {size}; a fakenect dump is the Kinect's {WIDTH}x{HEIGHT}")
    K = infos[0].K
    calibration = KinectCalibration().with_color_intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    stamps = [s for t in (topics.COLOR, topics.DEPTH) for s in reader.stamps(t).tolist()]
    t0 = min(stamps) if stamps else 0
    counts = {"r": 0, "d": 0}

    def frames() -> Iterator[tuple[str, int, int, np.ndarray]]:
        for topic, stamp, msg in _images(reader):
            ts = ((stamp - t0) // 1000 * DEVICE_TICKS_PER_US) % (1 << 32)
            if topic == topics.COLOR:
                rgb = codec.decode_color(msg.data)
                if rgb is None:
                    raise UserInputError(reader.path, f"colour message at {stamp} ns is not a decodable image")
                counts["r"] += 1
                yield "r", stamp, ts, rgb
            else:
                counts["d"] += 1
                yield "d", stamp, ts, unregister_depth(_depth_mm(reader, msg), calibration)

    if topics.COLOR not in reader.topic_types or topics.DEPTH not in reader.topic_types:
        raise UserInputError(reader.path, "has no colour and depth images to export (an odometry-only session?)")
    write_dump(folder, frames())
    result.written["fakenect dump"] = str(folder)
    result.counts.update({"colour frames (r-)": counts["r"], "depth frames (d-)": counts["d"]})
    factory = KinectCalibration()
    intrinsics = (K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    if not np.allclose(intrinsics, (factory.color_fx, factory.color_fy, factory.color_cx, factory.color_cy)):
        result.notes.append(f"not the Kinect's factory intrinsics: read it with `rnrnav import fakenect {folder} "
                            f"--intrinsics {','.join(f'{v:g}' for v in intrinsics)}`")
    result.notes.append("depth went through the Kinect's 11-bit disparity and registration: not lossless")
