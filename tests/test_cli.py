"""The command line: one console script, every subcommand listed, thin over the library."""

from __future__ import annotations

import json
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


def test_the_demo_runs_the_whole_pipeline_and_says_where_its_outputs_are(tmp_path):
    """`make demo` on tiny settings: survey, test drive, poses, map, renders, localization, navigation,
    report and recordings, each written where the closing lines say."""
    proc = subprocess.run([sys.executable, "-m", "rnrnav.demo", "--quick"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads((tmp_path / "demo_output" / "outputs.json").read_text())
    assert out["poses"]["posed"] == out["poses"]["frames"] > 0
    assert set(out["render_baselines_full_psnr"]) == {"mean-colour", "nearest-seen"} and "rnrmap++" in out["render_full_psnr"]
    assert set(out["localize_odometry_alone"]) == {"e_dist_m", "e_ori_deg", "rr"} and out["navigate"]["episodes"] == 1
    report = json.loads(Path(out["report"]["json"]).read_text())
    assert report["kinds"] == {"eval-render": 1, "localize": 1, "navigate": 1}
    for p in out["rrd"] + [out["report"]["html"], out["map"]]:
        assert Path(p).stat().st_size > 0 and str(p) in proc.stdout


def test_every_subcommand_has_a_description_and_shows_its_defaults(capsys):
    """The complaint: subcommands without a description line, and defaults (`sim --seconds 60`) not shown."""
    import argparse

    from rnrnav.cli import build_parser

    def walk(parser, name):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, child in action.choices.items():
                    yield from walk(child, f"{name} {sub}")
        yield name, parser

    for name, parser in walk(build_parser(), "rnrnav"):
        assert parser.description, f"{name} has no description"
        text = parser.format_help()
        for action in parser._actions:
            if (action.option_strings and isinstance(action.default, (int, float, str)) and action.default != argparse.SUPPRESS
                    and not isinstance(action.default, bool)):
                assert "default" in parser._get_formatter()._get_help_string(action), f"{name} {action.option_strings}"
    sim = build_parser()._subparsers._group_actions[0].choices["sim"]._subparsers._group_actions[0].choices["record"]
    assert "simulated seconds (default: 60.0)" in " ".join(sim.format_help().split())


@pytest.mark.parametrize("args, message", [
    (("--rate", "0"), "argument --rate: must be a frame rate in Hz > 0, got '0'"),
    (("--rate", "-5"), "argument --rate: must be a frame rate in Hz > 0, got '-5'"),
    (("--seconds", "-1"), "argument --seconds: must be a number of seconds >= 0 (0 records until Ctrl-C), got '-1'"),
    (("--resolution", "0x0"), "argument --resolution: resolution must be positive WIDTHxHEIGHT, got '0x0'"),
])
def test_record_synthetic_rejects_impossible_values_before_writing(cli, tmp_path, args, message):
    """--rate 0 was a ZeroDivisionError traceback that left OUT.partial behind; --seconds -1 recorded forever."""
    out = tmp_path / "live.mcap"
    code, _, err = cli("record", "synthetic", "--out", out, "--seconds", "1", *args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert list(tmp_path.iterdir()) == []
