"""`make demo`: the workbench's main job end to end in the simulated `lab`. Record a survey and a test
drive, recover the survey's camera poses (ORB + wheels + floor in the factor graph), build the RNR-Map++
from them with the shipped checkpoint, score its renders against the baselines, replay localization with
the particle filter on the test drive, run two navigation episodes on the map, and write the report and
the Rerun recordings; print where everything is and how to open it."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from recorders.errors import UserInputError

WORLD = "lab"


@dataclass(frozen=True)
class DemoSettings:
    survey_s: float = 60.0  # a quarter of the lab's tour: the map covers the landmarks the episodes use
    survey_resolution: tuple[int, int] = (320, 240)  # ORB needs corners; the encoder shrinks to 156 x 117 anyway
    test_s: float = 30.0
    test_resolution: tuple[int, int] = (160, 120)  # what the encoder needs (fx = 128 after standardisation)
    localize_every: int = 3
    render_frames: int = 8  # per split and variant in eval-render
    pairs: str = "0-2,1-4"  # red cabinet -> teddy poster, bookshelf -> whiteboard: both inside a 60 s survey's map
    max_steps: int = 120

    @classmethod
    def quick(cls) -> "DemoSettings":
        """The same pipeline on tiny settings: what the test suite runs."""
        return cls(survey_s=12.0, test_s=4.0, localize_every=6, render_frames=2, pairs="0-2", max_steps=4)


def run_demo(out_dir: Path, settings: DemoSettings = DemoSettings(), say: Callable[[str], None] = print
             ) -> dict[str, Any]:
    from analyses.eval_render import EvalRenderConfig, eval_render
    from analyses.navigation_episodes import NavigateConfig, navigate_world
    from analyses.report import ReportConfig, write_report
    from recorders.poses.recovery import PoseRecoveryConfig, recover_poses
    from recorders.sim.source import SimConfig, record_simulation
    from recorders.view import ViewConfig, view_session
    from workbench.localization.replay import LocalizeConfig, localize
    from workbench.mapping import BuildMapConfig, build_map

    out_dir.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    def step(name: str, fn: Callable[[], Any]) -> Any:
        say(f"[demo] {name} ...")
        t0 = time.perf_counter()
        result = fn()
        timings[name] = round(time.perf_counter() - t0, 1)
        say(f"[demo] {name}: {timings[name]} s")
        return result

    s = settings
    survey, test = out_dir / "lab_survey.mcap", out_dir / "lab_test.mcap"
    step("record the survey", lambda: record_simulation(
        SimConfig(WORLD, "survey", s.survey_s, 0, *s.survey_resolution), survey, overwrite=True))
    step("record the test drive", lambda: record_simulation(
        SimConfig(WORLD, "random", s.test_s, 1, *s.test_resolution), test, overwrite=True))
    posed = out_dir / "lab_survey_orb.mcap"
    poses = step("recover the survey's poses", lambda: recover_poses(
        PoseRecoveryConfig(survey, posed, "orb", overwrite=True)))
    map_path, map_rrd = out_dir / "lab.rnrmap", out_dir / "lab_map.rrd"
    built = step("build the RNR-Map++", lambda: build_map(
        BuildMapConfig(posed, map_path, pose_source="orb", rrd=map_rrd, overwrite=True)))
    runs = out_dir / "runs"
    rendered = step("score its renders (Table I analog)", lambda: eval_render(
        EvalRenderConfig(posed, runs / "eval_render", max_frames=s.render_frames, pose_source="orb")))
    loc_dir = runs / "localize_rnrnav"
    loc = step("replay localization with the particle filter", lambda: localize(
        LocalizeConfig(test, map_path, loc_dir, "rnrmap++-pf", every=s.localize_every, pose_source="ground_truth",
                       overwrite=True)))
    nav_dir = runs / "navigate_rnrnav"
    nav = step("run two navigation episodes", lambda: navigate_world(
        NavigateConfig(WORLD, nav_dir, "rnrnav", s.pairs, posed, "orb", max_steps=s.max_steps, force=True)))
    test_rrd = out_dir / "lab_test.rrd"
    step("write the test drive's Rerun recording", lambda: view_session(ViewConfig(test, test_rrd, overwrite=True)))
    report = step("write the report", lambda: write_report(
        ReportConfig((str(runs / "eval_render"), str(loc_dir), str(nav_dir)), out_dir / "report", overwrite=True)))
    total = round(sum(timings.values()), 1)
    rrds = [map_rrd, loc_dir / "localize.rrd", nav_dir / "navigate.rrd", test_rrd]
    summary = {
        "survey": str(survey), "survey_posed": str(posed), "test": str(test), "map": str(map_path),
        "poses": {"frames": poses.frames, "posed": poses.posed, "tracked": poses.tracked},
        "map_frames": built.frames,
        "render_full_psnr": {v: round(r["full"]["psnr"], 2) for v, r in rendered.metrics["variants"].items()},
        "render_baselines_full_psnr": {b: round(r["full"]["psnr"], 2)
                                       for b, r in rendered.metrics["baselines"].items()},
        "localize": {k: loc[k] for k in ("e_dist_m", "e_ori_deg", "rr", "step_ms_median")},
        "localize_odometry_alone": loc["odometry_baseline"],
        "navigate": {k: nav[k] for k in ("episodes", "success_rate", "success_rate_1m", "spl", "failure_causes")},
        "report": report.to_dict(), "rrd": [str(p) for p in rrds], "timings_s": timings, "total_s": total,
    }
    (out_dir / "outputs.json").write_text(json.dumps(summary, indent=2) + "\n")
    say("")
    say(f"poses:     {poses.posed}/{poses.frames} survey frames posed, {poses.tracked} tracked by vision")
    say(f"map:       {map_path} from {built.frames} frames")
    say(f"rendering: RNR-Map++ Full PSNR {summary['render_full_psnr'].get('rnrmap++')} dB, mean colour "
        f"{summary['render_baselines_full_psnr'].get('mean-colour')} dB, nearest seen "
        f"{summary['render_baselines_full_psnr'].get('nearest-seen')} dB")
    say(f"localize:  RNR-Nav {loc['e_dist_m']} m / {loc['e_ori_deg']} deg / RR {100 * loc['rr']:.1f} %; odometry alone "
        f"{loc['odometry_baseline']['e_dist_m']} m / {loc['odometry_baseline']['e_ori_deg']} deg / RR "
        f"{100 * loc['odometry_baseline']['rr']:.1f} %")
    say(f"navigate:  {nav['episodes']} episodes, success {100 * nav['success_rate']:.0f} %, causes {nav['failure_causes']}")
    say(f"total:     {total} s")
    say("")
    say(f"report:    {report.html}   (open it in a browser; Markdown twin {report.markdown})")
    bin_dir = Path(sys.executable).parent
    for p in rrds:
        say(f"rerun:     {bin_dir / 'rerun'} {p}")
    say(f"           or serve the test drive to a browser: {bin_dir / 'rnrnav'} view {test} --serve")
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rnrnav.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path.cwd() / "demo_output")
    parser.add_argument("--quick", action="store_true", help="tiny settings (what the tests run)")
    args = parser.parse_args(argv)
    try:
        run_demo(args.out, DemoSettings.quick() if args.quick else DemoSettings())
    except UserInputError as exc:
        print(f"rnrnav demo: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
