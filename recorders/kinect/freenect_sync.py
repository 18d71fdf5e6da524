"""ctypes binding of libfreenect's synchronous wrapper (`libfreenect_sync.so.0.5`): no compiled code of ours.

Both backends go through this one binding: the real driver, or libfreenect's own `fakenect`
replay library (same soname, loaded first so that libfreenect_sync binds to it). The libraries
are opened with RTLD_LAZY because fakenect lacks `freenect_camera_to_world`, which
libfreenect_sync references but we never call.
"""

from __future__ import annotations

import ctypes
import glob
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from recorders.errors import UserInputError
from recorders.kinect.calibration import HEIGHT, WIDTH

SYNC_LIBRARY = "libfreenect_sync.so.0.5"
SYNC_LIBRARY_ENV = "RNRNAV_FREENECT_SYNC"  # override the path of libfreenect_sync
FAKENECT_LIBRARY_ENV = "RNRNAV_FAKENECT_LIBRARY"  # override the path of fakenect's libfreenect
FAKENECT_GLOBS = ("/usr/lib/*/fakenect/libfreenect.so.0.5", "/usr/lib/fakenect/libfreenect.so.0.5",
                  "/usr/local/lib/fakenect/libfreenect.so.0.5", "/usr/local/lib/*/fakenect/libfreenect.so.0.5")
INSTALL_HINT = "install the Debian package libfreenect0.5 (apt install libfreenect0.5 libfreenect-bin)"

# libfreenect.h enums
RESOLUTION_MEDIUM = 1
VIDEO_RGB = 0
DEPTH_11BIT = 0
DEPTH_REGISTERED = 4
DEPTH_FORMATS = {"disparity": DEPTH_11BIT, "registered": DEPTH_REGISTERED}

_RTLD_LAZY = 0x0001
_RTLD_GLOBAL = 0x0100


@dataclass(frozen=True)
class Backend:
    kind: str  # "hardware" or "fakenect"
    sync_path: str
    fakenect_path: str | None = None


_loaded: tuple[Backend, ctypes.CDLL] | None = None


_libc = ctypes.CDLL(None)
_libc.dlopen.restype = ctypes.c_void_p
_libc.dlopen.argtypes = [ctypes.c_char_p, ctypes.c_int]
_libc.dlerror.restype = ctypes.c_char_p


def _dlopen(path: str, flags: int) -> tuple[int | None, str]:
    """dlopen with explicit flags (ctypes.CDLL always adds RTLD_NOW); returns (handle, error)."""
    handle = _libc.dlopen(path.encode(), flags)
    if handle:
        return handle, ""
    msg = _libc.dlerror()
    return None, msg.decode(errors="replace") if msg else "unknown error"


def find_fakenect_library() -> str | None:
    """Where Debian (or a source build) put fakenect's libfreenect, or None."""
    override = os.environ.get(FAKENECT_LIBRARY_ENV)
    if override:
        return override
    for pattern in FAKENECT_GLOBS:
        hits = sorted(glob.glob(pattern))
        if hits:
            return hits[0]
    return None


def load(fakenect: bool) -> ctypes.CDLL:
    """Load libfreenect_sync bound to the real driver or to fakenect (once per process)."""
    global _loaded
    sync_path = os.environ.get(SYNC_LIBRARY_ENV, SYNC_LIBRARY)
    if fakenect:
        fake = find_fakenect_library()
        if fake is None or not Path(fake).exists():
            raise UserInputError(fake or "fakenect", f"fakenect replay library not found: {INSTALL_HINT}")
        backend = Backend("fakenect", sync_path, fake)
    else:
        backend = Backend("hardware", sync_path)
    if _loaded is not None:
        if _loaded[0] != backend:
            raise RuntimeError(f"libfreenect is already loaded as {_loaded[0].kind}; one backend per process")
        return _loaded[1]
    if backend.fakenect_path:
        handle, error = _dlopen(backend.fakenect_path, _RTLD_LAZY | _RTLD_GLOBAL)
        if not handle:
            raise UserInputError(backend.fakenect_path, f"cannot load the fakenect library ({error})")
    handle, error = _dlopen(sync_path, _RTLD_LAZY)
    if not handle:
        raise UserInputError(sync_path, f"libfreenect is not installed or cannot be loaded ({error}); {INSTALL_HINT}")
    lib = ctypes.CDLL(sync_path, handle=handle)
    ptr = ctypes.POINTER(ctypes.c_void_p)
    u32 = ctypes.POINTER(ctypes.c_uint32)
    for name in ("freenect_sync_get_video_with_res", "freenect_sync_get_depth_with_res"):
        fn = getattr(lib, name)
        fn.argtypes = [ptr, u32, ctypes.c_int, ctypes.c_int, ctypes.c_int]
        fn.restype = ctypes.c_int
    lib.freenect_sync_stop.argtypes = []
    lib.freenect_sync_stop.restype = None
    _loaded = (backend, lib)
    return lib


class FreenectSync:
    """One Kinect (or fakenect replay) through libfreenect_sync: colour RGB and depth frames as numpy arrays."""

    def __init__(self, index: int = 0, depth_mode: str = "registered", fakenect: bool = False) -> None:
        if depth_mode not in DEPTH_FORMATS:
            raise ValueError(f"depth_mode must be one of {sorted(DEPTH_FORMATS)}")
        self.index = index
        self.depth_mode = depth_mode
        self._lib = load(fakenect)
        self._ptr = ctypes.c_void_p()
        self._ts = ctypes.c_uint32()
        self._open = False

    def get_video(self) -> tuple[np.ndarray, int]:
        """Block until the next colour frame: ((480, 640, 3) uint8 RGB copy, device timestamp)."""
        rc = self._lib.freenect_sync_get_video_with_res(ctypes.byref(self._ptr), ctypes.byref(self._ts),
                                                         self.index, RESOLUTION_MEDIUM, VIDEO_RGB)
        if rc != 0:
            raise OSError(f"libfreenect returned {rc} for a colour frame")
        self._open = True
        buf = (ctypes.c_uint8 * (WIDTH * HEIGHT * 3)).from_address(self._ptr.value)
        return np.frombuffer(buf, dtype=np.uint8).reshape(HEIGHT, WIDTH, 3).copy(), int(self._ts.value)

    def get_depth(self) -> tuple[np.ndarray, int]:
        """Block until the next depth frame: ((480, 640) uint16 copy, device timestamp); raw 11-bit
        disparity or registered millimetres as `depth_mode` says."""
        rc = self._lib.freenect_sync_get_depth_with_res(ctypes.byref(self._ptr), ctypes.byref(self._ts),
                                                         self.index, RESOLUTION_MEDIUM, DEPTH_FORMATS[self.depth_mode])
        if rc != 0:
            raise OSError(f"libfreenect returned {rc} for a depth frame")
        self._open = True
        buf = (ctypes.c_uint16 * (WIDTH * HEIGHT)).from_address(self._ptr.value)
        return np.frombuffer(buf, dtype=np.uint16).reshape(HEIGHT, WIDTH).copy(), int(self._ts.value)

    def close(self) -> None:
        """Stop the streams and the wrapper's thread (safe to call twice)."""
        if self._open:
            self._lib.freenect_sync_stop()
            self._open = False
