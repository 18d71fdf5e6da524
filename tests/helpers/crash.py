"""A task that takes its worker process down with it (as the kernel's OOM killer would)."""

import os


def die() -> None:
    os._exit(3)
