"""The command line: one console script, every subcommand listed, thin over the library."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COMMANDS = ("import", "record", "inspect", "recover", "view")


def test_help_lists_every_subcommand(cli):
    code, out, _ = cli("--help")
    assert code == 0
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("args", [("import", "tum", "--help"), ("import", "bag", "--help"), ("record", "synthetic", "--help"),
                                  ("inspect", "--help"), ("recover", "--help"), ("view", "--help")])
def test_subcommand_help(cli, args):
    assert cli(*args)[0] == 0


def test_console_script_is_installed_and_user_errors_exit_2(tmp_path):
    exe = Path(sys.executable).with_name("rnrnav")
    assert exe.exists(), "the rnrnav console script is not installed in this environment"
    proc = subprocess.run([str(exe), "import", "tum", str(tmp_path / "missing"), "--out", str(tmp_path / "s.mcap")],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"rnrnav: error: {tmp_path / 'missing'}: no such TUM sequence folder"]


def test_demo_runs_from_the_shipped_sample(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rnrnav.demo"], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "demo_output" / "teddy_sample.mcap").exists()
    assert (tmp_path / "demo_output" / "teddy_sample.rrd").exists()
    assert (tmp_path / "demo_output" / "teddy_sample.rnrmap").exists()
    assert "36 RGB-D frames with ground truth" in proc.stdout
