"""`make demo`: import the shipped TUM sample, inspect it, write a Rerun recording, build an RNR-Map++
with the shipped checkpoint; print where everything is."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from recorders.errors import UserInputError
from recorders.importing import ImportConfig, import_dataset
from recorders.session.inspect import InspectConfig, inspect_session
from recorders.view import ViewConfig, view_session
from workbench.mapping import BuildMapConfig, build_map

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "tum_fr3_teddy_36"


def run_demo(out_dir: Path) -> dict[str, str]:
    out_dir.mkdir(parents=True, exist_ok=True)
    session = out_dir / "teddy_sample.mcap"
    imported = import_dataset(ImportConfig("tum", SAMPLE, session, overwrite=True))
    report = inspect_session(InspectConfig(session))
    report.write_metrics(out_dir / "inspect.json")
    (out_dir / "inspect.txt").write_text(report.to_text() + "\n")
    viewed = view_session(ViewConfig(session, out_dir / "teddy_sample.rrd", overwrite=True))
    built = build_map(BuildMapConfig(session, out_dir / "teddy_sample.rnrmap", every=3, rrd=out_dir / "teddy_map.rrd",
                                     overwrite=True))
    frames = report.to_dict()["frames"]
    print(report.to_text())
    print()
    print(f"session:       {imported.recording.path}")
    print(f"inspection:    {out_dir / 'inspect.json'} ({frames['rgbd_with_ground_truth']} RGB-D frames with ground truth)")
    print(f"rerun:         {viewed.path}  (open with: .venv/bin/rerun {viewed.path})")
    print(f"RNR-Map++:     {built.path} from {built.frames} frames (shipped rnrmap++ checkpoint), "
          f"map view {out_dir / 'teddy_map.rrd'}")
    return {"session": str(session), "inspect": str(out_dir / "inspect.json"), "rrd": str(viewed.path),
            "map": str(built.path), "map_rrd": str(out_dir / "teddy_map.rrd")}


def main() -> int:
    try:
        paths = run_demo(Path.cwd() / "demo_output")
    except UserInputError as exc:
        print(f"rnrnav demo: error: {exc}", file=sys.stderr)
        return 2
    (Path.cwd() / "demo_output" / "outputs.json").write_text(json.dumps(paths, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
