"""`rnrnav view`: a session as a Rerun recording (.rrd), and serving it on 127.0.0.1."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from recorders import geometry, rerun_bridge
from recorders.alignment import display_alignment
from recorders.errors import UserInputError
from recorders.session import codec, topics
from recorders.session.reader import FrameConfig, SessionReader
from recorders.trajectory import Trajectory

LOCALHOST = "127.0.0.1"


@dataclass(frozen=True)
class ViewConfig:
    session: Path
    out: Path
    every: int = 1
    pose_source: str = "auto"
    overwrite: bool = False
    connect: str | None = None  # also stream to the Rerun viewer at this address


@dataclass
class ViewResult:
    path: Path
    frames: int
    root: str = rerun_bridge.WORLD


def view_session(config: ViewConfig) -> ViewResult:
    """Camera (pinhole, colour, depth), every pose source and the odometry, in one .rrd. Recovered
    sources are drawn aligned to the ground truth (and named so): they start at the identity."""
    out = Path(config.out)
    if out.suffix != ".rrd":
        raise UserInputError(out, "the Rerun recording must end in .rrd")
    if out.exists() and not config.overwrite:
        raise UserInputError(out, "already exists (pass --force to overwrite it)")
    tmp = out.with_name(out.name + ".partial")
    with SessionReader(config.session) as reader:
        has_images = topics.COLOR in reader.topic_types and topics.DEPTH in reader.topic_types
        assoc = reader.associate(FrameConfig(pose_source=config.pose_source, every=config.every)) if has_images else None
        infos = reader.camera_infos()
        rec = rerun_bridge.open_recording(tmp, f"{config.session.name}", connect=config.connect)
        trajectories = {s: reader.trajectory(s) for s in reader.pose_sources()}
        alignments = display_alignments(trajectories)
        for name, traj in trajectories.items():
            T = alignments.get(name)
            if T is None:
                rerun_bridge.log_trajectory(rec, name, traj.positions)
            else:
                rerun_bridge.log_trajectory(rec, rerun_bridge.aligned_name(name, topics.GROUND_TRUTH_SOURCE),
                                            (T @ traj.poses)[:, :3, 3])
        if assoc is not None and assoc.poses is not None and assoc.pose_source in alignments:
            assoc.poses = alignments[assoc.pose_source] @ assoc.poses  # the camera drawn where its trajectory is
        odom = reader.odometry()
        if odom is not None and len(odom):
            T_world_odom = _odometry_alignment(reader, assoc, odom)
            rerun_bridge.log_trajectory(rec, "odometry", (T_world_odom @ odom.poses)[:, :3, 3])
        n = 0
        if assoc is not None and infos:
            if len({tuple(i.K.ravel()) + (i.width, i.height) for i in infos}) == 1:
                rerun_bridge.log_pinhole(rec, infos[0].K, infos[0].width, infos[0].height)
            for k, cdata, ddata in reader.paired_messages(assoc):
                i, _ = assoc.frames[k]
                rerun_bridge.set_frame_time(rec, int(assoc.color_stamps_ns[i]), k)
                if assoc.poses is not None and np.all(np.isfinite(assoc.poses[k])):
                    rerun_bridge.log_camera_pose(rec, assoc.poses[k])
                cmsg = codec.deserialize(cdata, topics.TYPES[topics.COLOR])
                rerun_bridge.log_encoded_color(rec, bytes(cmsg.data), "png" if "png" in cmsg.format else "jpeg")
                dmsg = codec.deserialize(ddata, topics.TYPES[topics.DEPTH])
                depth_mm = np.asarray(dmsg.data, dtype=np.uint8).view("<u2").reshape(int(dmsg.height), int(dmsg.width))
                rerun_bridge.log_depth_mm(rec, depth_mm)
                n += 1
        rerun_bridge.close(rec)
    os.replace(tmp, out)
    return ViewResult(out, n)


def display_alignments(trajectories: dict[str, Trajectory]) -> dict[str, np.ndarray]:
    """T_world_source for every pose source but the ground truth, when there is one to align to."""
    ref = trajectories.get(topics.GROUND_TRUTH_SOURCE)
    if ref is None:
        return {}
    out = {}
    for name, traj in trajectories.items():
        T = None if name == topics.GROUND_TRUTH_SOURCE else display_alignment(traj, ref)
        if T is not None:
            out[name] = T
    return out


def _odometry_alignment(reader: SessionReader, assoc, odom) -> np.ndarray:
    """T_world_odom placing the odometry's first pose under the first posed camera (identity if none)."""
    if assoc is None or assoc.poses is None or assoc.odom_poses is None:
        return np.eye(4)
    T_base_camera = reader.static_transform()
    if T_base_camera is None:
        T_base_camera = np.eye(4)
    for k in range(len(assoc.frames)):
        if np.all(np.isfinite(assoc.poses[k])) and assoc.odom_valid[k]:
            return assoc.poses[k] @ geometry.invert(T_base_camera) @ geometry.invert(assoc.odom_poses[k])
    return np.eye(4)


def rerun_executable() -> str:
    """The `rerun` binary shipped in the rerun-sdk wheel, next to this interpreter."""
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.exists() else shutil.which("rerun")
    if not found:
        raise UserInputError(None, "the `rerun` viewer binary was not found (is rerun-sdk installed?)")
    return found


def serve_command(rrd: Path, web_port: int, grpc_port: int) -> list[str]:
    """The viewer command line: the bundled web viewer, bound to 127.0.0.1 only."""
    return [rerun_executable(), "--serve-web", "--bind", LOCALHOST, "--web-viewer-port", str(web_port),
            "--port", str(grpc_port), str(rrd)]


def viewer_url(web_port: int, grpc_port: int) -> str:
    """The web viewer's address with the recording's gRPC stream in `?url=`: the page alone shows nothing."""
    return f"http://{LOCALHOST}:{web_port}/?url={quote(f'rerun+http://{LOCALHOST}:{grpc_port}/proxy', safe='')}"


def serve_instructions(rrd: Path, web_port: int, grpc_port: int) -> str:
    """What to open, and the two ports a browser on another machine needs forwarded (both bound to 127.0.0.1)."""
    return (f"serving {rrd} (Ctrl-C to stop)\n"
            f"  open {viewer_url(web_port, grpc_port)}\n"
            f"  from another machine, forward both ports first (web viewer {web_port}, data {grpc_port}):\n"
            f"    ssh -L {web_port}:{LOCALHOST}:{web_port} -L {grpc_port}:{LOCALHOST}:{grpc_port} THIS_HOST")


def serve_rrd(rrd: Path, web_port: int = 9090, grpc_port: int = 9876) -> int:
    """Serve until Ctrl-C; stops the wrapper and the viewer process it spawns."""
    cmd = serve_command(rrd, web_port, grpc_port)
    print(serve_instructions(rrd, web_port, grpc_port), flush=True)
    proc = subprocess.Popen(cmd, start_new_session=True)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        os.killpg(proc.pid, 2)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
        return 0
