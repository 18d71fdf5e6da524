"""The method names and defaults the command line needs before anything heavy (torch) is imported."""

METHODS = ("odometry", "rnrmap", "rnrmap-pf", "rnrmap++", "rnrmap++-pf", "locnerf", "optim")
# the encoder whose maps each correlation method reads
ENCODER_OF = {"rnrmap": "rnrmap", "rnrmap-pf": "rnrmap", "rnrmap++": "rnrmap++", "rnrmap++-pf": "rnrmap++"}
DEFAULT_ODOM_NOISE = 0.1  # std of each increment's error as a share of its translation and rotation
