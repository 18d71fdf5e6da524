"""Derive samples/tum_fr3_teddy_36 from ../shared/data/tum_fr3_teddy_200 (how the shipped sample was made).

Every 5th colour frame from the 5th on (36 frames over 6 s), its associated depth frame, and the
ground truth over the same span. Colour re-encoded as JPEG q90, depth as 16-bit PNG (values
unchanged, metres = value / 5000), so the sample stays under 5 MB.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import cv2

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from recorders.session.associate import associate  # noqa: E402
from recorders.sources.text_formats import read_tum_list  # noqa: E402

SRC = REPO.parent / "shared" / "data" / "tum_fr3_teddy_200"
DST = REPO / "samples" / "tum_fr3_teddy_36"


def main() -> None:
    colors = read_tum_list(SRC / "rgb.txt")
    depths = read_tum_list(SRC / "depth.txt")
    pairs = dict(associate([t for t, _ in colors], [t for t, _ in depths], 20_000_000))
    chosen = [i for i in range(5, len(colors), 5) if i in pairs][:36]
    if DST.exists():
        shutil.rmtree(DST)
    (DST / "rgb").mkdir(parents=True)
    (DST / "depth").mkdir()
    rgb_lines, depth_lines = [], []
    for i in chosen:
        tc, fc = colors[i]
        td, fd = depths[pairs[i]]
        name_c, name_d = Path(fc).stem, Path(fd).stem
        cv2.imwrite(str(DST / "rgb" / f"{name_c}.jpg"), cv2.imread(str(SRC / fc)), [cv2.IMWRITE_JPEG_QUALITY, 90])
        cv2.imwrite(str(DST / "depth" / f"{name_d}.png"), cv2.imread(str(SRC / fd), cv2.IMREAD_UNCHANGED),
                    [cv2.IMWRITE_PNG_COMPRESSION, 9])
        rgb_lines.append(f"{name_c} rgb/{name_c}.jpg")
        depth_lines.append(f"{name_d} depth/{name_d}.png")
    header = "# file: 'rgbd_dataset_freiburg3_teddy.bag' (every 5th frame, see samples/make_teddy_sample.py)\n"
    (DST / "rgb.txt").write_text("# color images\n" + header + "# timestamp filename\n" + "\n".join(rgb_lines) + "\n")
    (DST / "depth.txt").write_text("# depth maps\n" + header + "# timestamp filename\n" + "\n".join(depth_lines) + "\n")
    t0, t1 = colors[chosen[0]][0] - 50_000_000, colors[chosen[-1]][0] + 50_000_000
    gt = [line for line in (SRC / "groundtruth.txt").read_text().splitlines()
          if line.startswith("#") or t0 <= int(float(line.split()[0]) * 1e9) <= t1]
    (DST / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    print(f"wrote {len(chosen)} frames to {DST}")


if __name__ == "__main__":
    main()
