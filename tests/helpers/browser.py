"""A screenshot of a page in headless Chromium (Debian's `chromium`), driven over the DevTools protocol so
that it waits in real time for a WebAssembly app such as Rerun's web viewer (Chromium's own --screenshot
fires before the viewer has loaded). Used by the tests and to take the docs' screenshots:

    .venv/bin/python -m tests.helpers.browser URL OUT.png [--wait 25]
"""

from __future__ import annotations

import argparse
import base64
import json
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Callable


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(url: str, out: Path, wait_s: float = 25.0, size: tuple[int, int] = (1400, 850),
               until: Callable[[bytes], bool] | None = None, timeout_s: float = 120.0) -> Path:
    """Load `url`, wait `wait_s` seconds, write a PNG of the viewport to `out`. With `until`, keep taking
    screenshots every few seconds (up to `timeout_s`) until one satisfies it: a slow machine loads later."""
    import websocket  # websocket-client

    exe = chromium()
    if exe is None:
        raise RuntimeError("chromium is not installed (apt-get install chromium)")
    port = _free_port()
    # child processes (crashpad, the GPU process) may still write the profile after the browser exits
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        proc = subprocess.Popen([exe, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                                 "--enable-unsafe-swiftshader", "--no-first-run", f"--user-data-dir={profile}",
                                 f"--window-size={size[0]},{size[1]}", "--remote-debugging-address=127.0.0.1",
                                 f"--remote-debugging-port={port}", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            target = None
            deadline = time.time() + 30
            while target is None and time.time() < deadline:
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                        target = next(t for t in json.loads(r.read()) if t.get("type") == "page")
                except (OSError, StopIteration, ValueError):
                    time.sleep(0.3)
            if target is None:
                raise RuntimeError("headless chromium did not open its DevTools port")
            ws = websocket.create_connection(target["webSocketDebuggerUrl"], timeout=60, suppress_origin=True)
            ws.send(json.dumps({"id": 1, "method": "Page.navigate", "params": {"url": url}}))
            time.sleep(wait_s)
            start, shot_id = time.time(), 1
            while True:
                shot_id += 1
                ws.send(json.dumps({"id": shot_id, "method": "Page.captureScreenshot", "params": {"format": "png"}}))
                while True:
                    msg = json.loads(ws.recv())
                    if msg.get("id") == shot_id:
                        break
                png = base64.b64decode(msg["result"]["data"])
                if until is None or until(png) or time.time() - start > timeout_s:
                    break
                time.sleep(3.0)
            ws.close()
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    out = Path(out)
    out.write_bytes(png)
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("url")
    p.add_argument("out", type=Path)
    p.add_argument("--wait", type=float, default=25.0)
    p.add_argument("--size", default="1400x850")
    a = p.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    print(screenshot(a.url, a.out, a.wait, (w, h)))
