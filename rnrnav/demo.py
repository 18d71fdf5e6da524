"""`make demo`: import the shipped TUM sample, inspect it, write a Rerun recording; print where."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from recorders.errors import UserInputError
from recorders.importing import ImportConfig, import_dataset
from recorders.session.inspect import InspectConfig, inspect_session
from recorders.view import ViewConfig, view_session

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
    frames = report.to_dict()["frames"]
    print(report.to_text())
    print()
    print(f"session:       {imported.recording.path}")
    print(f"inspection:    {out_dir / 'inspect.json'} ({frames['rgbd_with_ground_truth']} RGB-D frames with ground truth)")
    print(f"rerun:         {viewed.path}  (open with: .venv/bin/rerun {viewed.path})")
    return {"session": str(session), "inspect": str(out_dir / "inspect.json"), "rrd": str(viewed.path)}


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
