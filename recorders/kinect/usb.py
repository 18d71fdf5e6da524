"""Is a Kinect v1 plugged in, and may we open it? Answered from sysfs before libfreenect is asked,
so that the user gets one line saying which (libfreenect itself only says "could not open")."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from recorders.errors import UserInputError

MICROSOFT = "045e"
CAMERA_PRODUCTS = {"02ae": "Kinect v1 (Xbox 360) camera", "02bf": "Kinect for Windows camera"}
SYSFS_USB = Path("/sys/bus/usb/devices")
DEVFS_USB = Path("/dev/bus/usb")
PERMISSION_HINT = ("add the udev rule from docs/recording-on-the-jackal.md (or join the plugdev group), "
                   "then unplug and replug the Kinect")


@dataclass(frozen=True)
class KinectUsb:
    product: str
    node: Path  # /dev/bus/usb/BBB/DDD

    @property
    def accessible(self) -> bool:
        return os.access(self.node, os.R_OK | os.W_OK)


def _read(path: Path) -> str:
    try:
        return path.read_text().strip()
    except OSError:
        return ""


def find_kinects(sysfs: Path = SYSFS_USB, devfs: Path = DEVFS_USB) -> list[KinectUsb]:
    """Kinect v1 camera devices on the USB bus, in bus order."""
    found = []
    for dev in sorted(sysfs.glob("*")) if sysfs.is_dir() else []:
        if _read(dev / "idVendor") != MICROSOFT or _read(dev / "idProduct") not in CAMERA_PRODUCTS:
            continue
        try:
            bus, num = int(_read(dev / "busnum")), int(_read(dev / "devnum"))
        except ValueError:
            continue
        found.append(KinectUsb(CAMERA_PRODUCTS[_read(dev / "idProduct")], devfs / f"{bus:03d}" / f"{num:03d}"))
    return found


def check_kinect(index: int = 0, sysfs: Path = SYSFS_USB, devfs: Path = DEVFS_USB) -> KinectUsb | None:
    """Raise a UserInputError when Kinect `index` is absent or not openable; None when this machine
    has no sysfs to ask (then libfreenect decides)."""
    if not sysfs.is_dir():
        return None
    kinects = find_kinects(sysfs, devfs)
    if not kinects:
        raise UserInputError("kinect", f"no Kinect v1 on USB (no {MICROSOFT}:02ae or {MICROSOFT}:02bf device in "
                                       f"{sysfs}); is it plugged in and on its 12 V supply?")
    if index >= len(kinects):
        raise UserInputError("kinect", f"Kinect #{index} requested but only {len(kinects)} found")
    kinect = kinects[index]
    if not kinect.node.exists():
        raise UserInputError(kinect.node, f"the {kinect.product} has no device node; {PERMISSION_HINT}")
    if not kinect.accessible:
        raise UserInputError(kinect.node, f"no permission to open the {kinect.product}; {PERMISSION_HINT}")
    return kinect
