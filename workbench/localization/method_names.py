"""The method names and defaults the command line needs before anything heavy (torch) is imported."""

METHODS = ("odometry", "rnrmap", "rnrmap-pf", "rnrmap++", "rnrmap++-pf", "locnerf", "optim")
# the encoder whose maps each correlation method reads
ENCODER_OF = {"rnrmap": "rnrmap", "rnrmap-pf": "rnrmap", "rnrmap++": "rnrmap++", "rnrmap++-pf": "rnrmap++"}
# methods that search the whole map for their first pose unless told where to start
GLOBAL_START = ("rnrmap", "rnrmap++", "rnrmap-pf", "rnrmap++-pf", "locnerf")
FROM_TRUTH = "-from-truth"  # the row of a filter started at the true first pose, where odometry alone starts
DEFAULT_ODOM_NOISE = 0.1  # std of each increment's error as a share of its translation and rotation
RECOVERIES = ("inject", "rival")  # the filter's answers to a better match elsewhere (FilterConfig.recovery)
