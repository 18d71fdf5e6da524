"""Every Rerun entity path and timeline of the workbench, in one place, so every command lays data out
alike and a blueprint or a test names the same paths. Names only: what is drawn there is up to the
module that logs it (recorders/rerun_bridge.py for sessions, workbench/rerun_views.py for maps,
localization, navigation and training).

  world                                  view coordinates (z up)
  world/camera                           Transform3D camera-to-world, per frame
  world/camera/image                     Pinhole (K, resolution, RDF)
  world/camera/image/rgb, .../depth      EncodedImage (the session's bytes); DepthImage (mm)
  world/trajectory/<source>              LineStrips3D of a pose source; <source>_aligned_to_ground_truth
  world/trajectory/<source>/keyframes    Points3D of a recovered source's keyframes
  world/map/{cells,latent_pca,weights,occupancy}         RNR-Map++: codes as cells, images of M, N, occupancy
  world/localization/{estimate,ground_truth,particles}   a replay on the floor
  localization/{heatmap,error_m,error_deg}               its heatmap and errors (time series)
  world/navigation/blocked, world/navigation/episode_NN/{estimate,ground_truth,goal,path}
  navigation/episode_NN/action                           the discrete action taken (text log)
  train/<stat>, train/sample/{target,render}             training curves and samples
Timelines: `time` (sensor time), `frame` (frame index), `step` (training step).
"""

from __future__ import annotations

APPLICATION_ID = "rnrnav"
TIMELINE = "time"
FRAME_TIMELINE = "frame"
TRAIN_STEP = "step"

WORLD = "world"
CAMERA = "world/camera"
IMAGE = "world/camera/image"
RGB = "world/camera/image/rgb"
DEPTH = "world/camera/image/depth"
TRAJECTORY = "world/trajectory"

MAP = "world/map"
LOCALIZATION = "world/localization"
LOCALIZATION_PLOTS = "localization"
NAVIGATION = "world/navigation"
NAVIGATION_LOG = "navigation"
TRAIN = "train"


def episode(index: int) -> str:
    return f"episode_{index:02d}"
