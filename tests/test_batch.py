"""Batch runs: localize-table and eval-render over several sessions, serially, on local workers and on a
local Ray of 2 CPUs, give the same results bit for bit (timings aside); a failed session is named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analyses.batch import BatchConfig, Task, run_tasks
from recorders.sim.source import SimConfig, record_simulation

TIMING_KEYS = {"step_ms_median", "step_ms_p95", "machine", "render_s_per_frame", "wall_s"}


@pytest.fixture(scope="module")
def sessions(tmp_path_factory) -> list[Path]:
    root = tmp_path_factory.mktemp("batch")
    paths = []
    for seed, world in ((0, "apartment:4"), (1, "apartment:5")):
        p = root / f"drive{seed}.mcap"
        record_simulation(SimConfig(world, "random", 3.0, seed, 160, 120), p)
        paths.append(p)
    return paths


def _results(table: Path) -> dict[str, tuple]:
    """Every run's figures and its per-frame estimates, timings left out."""
    out = {}
    for r in json.loads((table / "localize_table.json").read_text())["runs"]:
        errors = (table / "runs" / r["label"] / r["name"] / "errors.csv").read_text().splitlines()
        rows = [",".join(c for i, c in enumerate(line.split(",")) if i != 10) for line in errors]  # column 10: step_ms
        out[f"{r['label']} {r['name']}"] = ({k: v for k, v in r.items() if k not in TIMING_KEYS and k != "map"}, rows)
    return out


def test_localize_table_on_local_workers_and_on_ray_equals_the_serial_run(sessions, cli, tmp_path):
    common = ["--every", "6", "--max-frames", "4", "--methods", "odometry", "rnrmap++-pf", "--threads", "1", "--json"]
    for name, extra in (("serial", []), ("workers", ["--workers", "2"]), ("ray", ["--ray", "auto"])):
        code, _, err = cli("localize-table", *sessions, "--out", tmp_path / name, *common, *extra)
        assert code == 0, err
    serial = _results(tmp_path / "serial")
    assert len(serial) == 4
    for other in ("workers", "ray"):
        got = _results(tmp_path / other)
        for key in serial:
            assert got[key][1] == serial[key][1], f"{other}: {key} estimates differ"
            assert {k: v for k, v in got[key][0].items() if k != "session"} == \
                   {k: v for k, v in serial[key][0].items() if k != "session"}


def test_a_failed_session_is_named_and_the_others_finish(sessions, cli, tmp_path):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"\x89MCAP0\r\nnot really")
    code, _, err = cli("localize-table", sessions[0], broken, "--out", tmp_path / "t", "--every", "6", "--max-frames",
                       "3", "--methods", "odometry", "--workers", "2", "--threads", "1")
    assert code == 2 and "failed: broken" in err and str(broken) in err
    table = (tmp_path / "t" / "localize_table.md").read_text()
    assert "**failed**" in table and "## drive0" in table
    assert (tmp_path / "t" / "runs" / "drive0" / "odometry" / "metrics.json").exists()


def test_eval_render_of_several_sessions_writes_each_run_and_the_table_over_them(sessions, cli, tmp_path):
    code, out, err = cli("eval-render", *sessions, "--out", tmp_path / "e", "--max-frames", "2", "--variants",
                         "rnrmap++", "--workers", "2", "--threads", "1", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert len(summary["finished"]) == 2 and not summary["failed"]
    assert summary["table_i"][0]["Method"] == "RNR-Map++" and summary["table_i"][0]["Sessions"] == 2
    assert "±" in summary["table_i"][0]["Full PSNR"]
    for s in sessions:
        assert (tmp_path / "e" / s.stem / "metrics.json").exists()


def test_a_task_that_raises_is_reported_not_raised():
    tasks = [Task("fine", "posixpath:basename", {"p": "x/y"}), Task("bad", "posixpath:basename", {"p": None})]
    first, second = run_tasks(tasks, BatchConfig(threads=1))
    assert first.ok and first.value == "y"
    assert not second.ok and "TypeError" in second.error


def test_a_worker_that_dies_fails_its_task_not_the_batch():
    tasks = [Task("crash", "tests.helpers.crash:die"), Task("fine", "posixpath:basename", {"p": "a/b"})]
    outcomes = run_tasks(tasks, BatchConfig(workers=2, threads=1))
    assert [o.name for o in outcomes] == ["crash", "fine"]
    assert not outcomes[0].ok and "worker died" in outcomes[0].error
