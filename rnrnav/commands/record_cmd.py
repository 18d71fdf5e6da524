"""`rnrnav record kinect|synthetic --out S.mcap [--seconds N]`: live sources through the recorder core."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.arguments import positive_number
from rnrnav.output import print_result


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution must be WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"resolution must be positive WIDTHxHEIGHT, got {text!r}")
    return w, h


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number of seconds >= 0 (0 records until Ctrl-C), got {text!r}")
    return value


def _floats(count: int, what: str):
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) != count:
            raise argparse.ArgumentTypeError(f"{what} must be {count} comma-separated numbers, got {text!r}")
        return values
    return parse


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--color-format", choices=("jpeg", "png"), default="jpeg")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a live source to a session (Ctrl-C stops cleanly)",
                       description="Record a live source through the recorder core (background writer, drops counted).")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="SOURCE")
    k = kinds.add_parser("kinect", help="a Kinect v1 through libfreenect (or a fakenect dump with --replay)",
                         description="Record colour and registered depth from a Kinect v1. Ctrl-C stops cleanly; "
                                     "after a crash, `rnrnav recover S.mcap.partial`. See docs/recording-on-the-jackal.md.")
    _add_common(k)
    k.add_argument("--seconds", type=_seconds, default=0.0, help="duration; 0 (default) records until Ctrl-C")
    k.add_argument("--resolution", type=_resolution, default=(640, 480), help="640x480 (default), 320x240 or 160x120")
    k.add_argument("--index", type=int, default=0, help="which Kinect, when several are plugged in")
    k.add_argument("--depth-mode", choices=("registered", "disparity"), default=None,
                   help="registered: libfreenect registers depth with the unit's own tables (default on hardware); "
                        "disparity: raw disparity converted and registered with the factory model (always for --replay)")
    k.add_argument("--replay", type=Path, metavar="DUMP", help="replay a fakenect-record dump instead of the device")
    add_kinect_geometry(k)
    k.set_defaults(run=run_kinect)
    s = kinds.add_parser("synthetic", help="a synthetic RGB-D camera on a robot driving a circle (no hardware)")
    _add_common(s)
    s.add_argument("--seconds", type=_seconds, default=10.0, help="duration; 0 records until Ctrl-C")
    s.add_argument("--resolution", type=_resolution, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    s.add_argument("--rate", type=positive_number("a frame rate in Hz"), default=30.0, help="frame rate (Hz)")
    s.set_defaults(run=run)


def _report(args: argparse.Namespace, result, extra: dict | None = None) -> None:
    def text() -> str:
        how = f" (stopped by {result.stopped_by})" if result.stopped_by else ""
        missed = f", {extra['driver_missed_frames']} missed by the driver" if extra else ""
        if extra and "replay" in extra:
            missed += f", {extra['replay']['tail_not_replayed']} at the dump's end not replayed"
        return (f"wrote {result.path}{how}: {result.counts.get('/camera/color/image_raw/compressed', 0)} frames, "
                f"{result.dropped_frames} dropped{missed}, {result.bytes_written / 1e6:.1f} MB")

    print_result(args.json, {**result.to_dict(), **(extra or {})}, text)


def run(args: argparse.Namespace) -> int:
    from recorders.live import LiveRecordConfig, record_live
    from recorders.sources.synthetic import SyntheticSource

    w, h = args.resolution
    source = SyntheticSource(width=w, height=h, rate_hz=args.rate, seconds=args.seconds)
    result = record_live(source, LiveRecordConfig(args.out, args.color_format, overwrite=args.force,
                                                  progress=not args.quiet))
    _report(args, result)
    return 0


def run_kinect(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from recorders.live import LiveRecordConfig, record_live
    from recorders.sources.kinect import RECORDER_QUEUE_SAMPLES, KinectSource

    depth_mode = args.depth_mode or ("disparity" if args.replay is not None else "registered")
    config = kinect_config(args, depth_mode, index=args.index, resolution=args.resolution, seconds=args.seconds,
                           replay=args.replay)
    live = LiveRecordConfig(args.out, args.color_format, queue_size=RECORDER_QUEUE_SAMPLES, overwrite=args.force,
                            progress=not args.quiet)
    live.check_output()
    source = KinectSource(config).open()
    try:
        result = record_live(source, live)
    finally:
        source.close()
    extra: dict = {"driver_missed_frames": source.driver_missed}
    if source.replay_stats is not None:
        extra = {"driver_missed_frames": source.replay_stats.driver_missed, "replay": asdict(source.replay_stats)}
    _report(args, result, extra)
    return 0


def add_kinect_geometry(p: argparse.ArgumentParser) -> None:
    """--intrinsics and --mount, shared by `record kinect` and `import fakenect`."""
    p.add_argument("--intrinsics", type=_floats(4, "--intrinsics"), metavar="FX,FY,CX,CY",
                   help="your calibrated colour intrinsics at 640x480 (default: Kinect v1 factory 525,525,319.5,239.5)")
    p.add_argument("--mount", type=_floats(4, "--mount"), metavar="X,Y,Z,PITCH_DEG",
                   help="camera on base_link: metres ahead, left, up, and degrees pitched down (default 0.1,0,0.5,0)")


def kinect_config(args: argparse.Namespace, depth_mode: str, **kwargs):
    """KinectConfig from --intrinsics/--mount plus the given fields."""
    import math

    from recorders.kinect.calibration import KinectCalibration
    from recorders.kinect.frames import DEFAULT_MOUNT
    from recorders.sources.kinect import KinectConfig

    calibration = KinectCalibration()
    if args.intrinsics:
        calibration = calibration.with_color_intrinsics(*args.intrinsics)
    mount = DEFAULT_MOUNT if args.mount is None else (*args.mount[:3], math.radians(args.mount[3]))
    return KinectConfig(depth_mode=depth_mode, calibration=calibration, mount=mount, **kwargs)
