"""`rnrnav report` and `rnrnav compare` on real localize and eval-render runs of a short simulated drive,
and navigate runs of two worlds (written as navigate writes them) for the over-worlds statistics."""

from __future__ import annotations

import base64
import csv
import json
from pathlib import Path

import pytest

from analyses.navigation_episodes import CSV_COLUMNS
from recorders.sim.source import SimConfig, record_simulation


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    from rnrnav.cli import main

    root = tmp_path_factory.mktemp("report")
    session = root / "drive.mcap"
    record_simulation(SimConfig("apartment:3", "random", 4.0, 0, 160, 120), session)
    mp = root / "drive.rnrmap"
    assert main(["build-map", str(session), "--out", str(mp), "--every", "5", "--json"]) == 0
    out = {"session": session, "map": mp}
    for method in ("odometry", "rnrmap++-pf"):
        out[method] = root / method
        assert main(["localize", str(session), "--map", str(mp), "--method", method, "--out", str(out[method]),
                     "--every", "6", "--max-frames", "6", "--no-rrd", "--json"]) == 0
    out["eval"] = root / "eval"
    assert main(["eval-render", str(session), "--out", str(out["eval"]), "--max-frames", "2", "--variants", "rnrmap",
                 "rnrmap++", "--json"]) == 0
    for world, success in (("lab", 0.1), ("corridor", 0.3)):
        run = root / f"nav_{world}"
        (run / "episodes").mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps({
            "method": "rnrnav", "world": world, "episodes": 10, "success_rate": success, "success_rate_1m": 0.5,
            "spl": success / 2, "collisions": 1, "loc_ms_median": 80.0, "steps_median": 40.0}))
        with open(run / "episodes.csv", "w", newline="") as f:
            w = csv.DictWriter(f, CSV_COLUMNS)
            w.writeheader()
            w.writerow({c: "" for c in CSV_COLUMNS} | {"episode": 0, "start": "a", "goal": "b", "success": True})
        out[f"nav_{world}"] = run
    return out


def test_report_writes_the_three_tables_with_their_baselines_plots_and_provenance(runs, cli, tmp_path):
    code, out, err = cli("report", runs["eval"], runs["odometry"], runs["rnrmap++-pf"], runs["nav_lab"],
                         runs["nav_corridor"], "--out", tmp_path / "rep", "--json")
    assert code == 0, err
    where = json.loads(out)
    assert where["kinds"] == {"eval-render": 1, "localize": 2, "navigate": 2}
    report = json.loads(Path(where["json"]).read_text())
    t1 = {r["Method"]: r for r in report["tables"]["table_i"]}
    assert {"RNR-Map", "RNR-Map++", "Mean colour (baseline)", "Nearest Seen (reprojected) (baseline)"} <= set(t1)
    metrics = json.loads((runs["eval"] / "metrics.json").read_text())
    assert t1["RNR-Map++"]["Full PSNR"] == f"{metrics['variants']['rnrmap++']['full']['psnr']:.2f}"
    t2 = {r["Method"]: r for r in report["tables"]["table_ii"]}
    pf = json.loads((runs["rnrmap++-pf"] / "metrics.json").read_text())
    odo = json.loads((runs["odometry"] / "metrics.json").read_text())
    assert t2["RNR-Map++ w/ PF (RNR-Nav)"]["E_dist (m)"] == f"{pf['e_dist_m']:.3f}"
    # odometry alone appears once: the method's run and the baseline every run carries are the same replay
    assert t2["Odometry alone (baseline)"]["E_dist (m)"] == f"{odo['e_dist_m']:.3f}"
    assert t2["Odometry alone (baseline)"]["Sessions"] == 1
    t3 = report["tables"]["table_iii"][0]
    assert t3["SR (%) over worlds"] == "20.0 ± 14.1" and t3["lab SR (%)"] == "10.0" and t3["Episodes"] == 20
    page = Path(where["html"]).read_text()
    for heading in ("Table I analog", "Table II analog", "Table III analog", "Runs"):
        assert heading in page
    images = page.split("data:image/png;base64,")[1:]
    assert len(images) == len(report["figures"]) >= 4  # trajectories, errors, PSNR, render grid, navigation, timings
    for img in images:
        assert base64.b64decode(img.split("'", 1)[0])[:8] == b"\x89PNG\r\n\x1a\n"
    md = Path(where["markdown"]).read_text()
    for name in report["figures"]:
        assert f"(figures/{name})" in md and (tmp_path / "rep" / "figures" / name).stat().st_size > 0
    runs_rows = {r["path"]: r for r in report["runs"]}
    assert runs_rows[str(runs["rnrmap++-pf"])]["metrics"]["machine"]["cpus"] >= 1
    assert any(c["sha256"] for c in runs_rows[str(runs["rnrmap++-pf"])]["metrics"]["checkpoints"])


def test_report_refuses_what_is_not_a_finished_run_in_one_line(runs, cli, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metrics.json").write_text("{not json")
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "metrics.json.partial").write_text("{}")
    cases = [(tmp_path / "missing", "no such run directory"), (broken, "not valid JSON"),
             (unfinished, "unfinished run")]
    for path, problem in cases:
        code, _, err = cli("report", path, "--out", tmp_path / "r")
        assert code == 2 and problem in err and len(err.strip().splitlines()) == 1, err
    assert cli("report", runs["odometry"], "--out", tmp_path / "r")[0] == 0
    code, _, err = cli("report", runs["odometry"], "--out", tmp_path / "r")
    assert code == 2 and "--force" in err


def test_compare_shows_each_figure_and_its_difference(runs, cli):
    code, out, err = cli("compare", runs["odometry"], runs["rnrmap++-pf"], "--json")
    assert code == 0, err
    c = json.loads(out)
    a = json.loads((runs["odometry"] / "metrics.json").read_text())
    b = json.loads((runs["rnrmap++-pf"] / "metrics.json").read_text())
    row = {r["figure"]: r for r in c["figures"]}["e_dist_m"]
    assert row["a"] == a["e_dist_m"] and row["b"] == b["e_dist_m"]
    assert row["b_minus_a"] == pytest.approx(b["e_dist_m"] - a["e_dist_m"])
    assert row["better"] == ("a" if a["e_dist_m"] < b["e_dist_m"] else "b" if b["e_dist_m"] < a["e_dist_m"] else "=")
    assert c["setup_differences"]["method"] == ["odometry", "rnrmap++-pf"]
    code, _, err = cli("compare", runs["odometry"], runs["eval"])
    assert code == 2 and "of one kind" in err


def test_a_kidnapped_replay_is_its_own_row_and_not_a_baseline(tmp_path):
    from analyses.report_tables import localize_rows, table_ii
    from analyses.run_loading import Run

    def run(name, method, e, kidnap=None):
        m = {"method": method, "session": "/d/lab_random.mcap", "frames": 10, "e_dist_m": e, "e_ori_deg": 1.0,
             "rr": 0.5, "step_ms_median": 1.0, "odometry_baseline": {"e_dist_m": 9.0 if kidnap else 0.3,
                                                                     "e_ori_deg": 2.0, "rr": 0.9}}
        if kidnap:
            m["kidnap"] = kidnap
        return Run("localize", tmp_path / name, m)

    runs = [run("pf", "rnrmap++-pf", 1.0), run("kid", "rnrmap++-pf", 3.0, {"at_frame": 5})]
    t2 = {r["Method"]: r for r in table_ii(localize_rows(runs)).to_dict(orient="records")}
    assert t2["RNR-Map++ w/ PF (RNR-Nav)"]["E_dist (m)"] == "1.000"
    assert t2["RNR-Map++ w/ PF (RNR-Nav), kidnapped"]["E_dist (m)"] == "3.000"
    assert t2["Odometry alone (baseline)"]["E_dist (m)"] == "0.300"  # not averaged with the kidnapped 9.0
    assert runs[0].slug != runs[1].slug


def test_a_refined_map_is_its_own_table_i_row_beside_the_encoders(tmp_path):
    from analyses.report_tables import render_rows, table_i
    from analyses.run_loading import Run

    figures = lambda p: {"seen": {"psnr": p, "ssim": 0.5, "lpips": None}, "full": {"psnr": p, "ssim": 0.5, "lpips": None}}  # noqa: E731
    m = {"variants": {"rnrmap++": figures(14.6)}, "refined": {"rnrmap++": figures(15.9)},
         "baselines": {"mean-colour": figures(14.3)}, "session": "/d/teddy.mcap", "frames": {"seen": 2, "full": 2}}
    t1 = {r["Method"]: r for r in table_i(render_rows([Run("eval-render", tmp_path / "e", m)])).to_dict(orient="records")}
    assert t1["RNR-Map++"]["Full PSNR"] == "14.60" and t1["RNR-Map++, map refined"]["Full PSNR"] == "15.90"
    assert list(t1) == ["RNR-Map++", "RNR-Map++, map refined", "Mean colour (baseline)"]
