"""Shared fixtures. Data from ../shared/data is optional locally (skip) but required under CI=true."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = REPO.parent / "shared" / "data"
SAMPLE = REPO / "samples" / "tum_fr3_teddy_36"  # shipped: 36 real frames of fr3_teddy


def shared(relative: str) -> Path:
    """Path of a file under ../shared/data; skips the test when it is absent (fails under CI)."""
    path = SHARED_DATA / relative
    if not path.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"../shared/data/{relative} is missing under CI")
        pytest.skip(f"../shared/data/{relative} is not available")
    return path


@pytest.fixture
def teddy_dir() -> Path:
    return shared("tum_fr3_teddy_200")


@pytest.fixture(scope="session")
def sample_session(tmp_path_factory) -> Path:
    """The shipped sample imported once per test run; tests only read it."""
    from rnrnav.cli import main

    out = tmp_path_factory.mktemp("sample") / "sample.mcap"
    assert main(["import", "tum", str(SAMPLE), "--out", str(out)]) == 0
    return out


@pytest.fixture
def cli(capsys):
    """Run `rnrnav ARGS...` in-process; returns (exit code, stdout, stderr)."""
    from rnrnav.cli import main

    def _run(*args: str) -> tuple[int, str, str]:
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse usage errors
            code = int(exc.code or 0)
        out, err = capsys.readouterr()
        return code, out, err

    return _run
