"""Navigation method names and the encoder each localizes with: what the command line needs before torch."""

NAV_METHODS = ("rnrnav", "rnrmap-optim", "odometry")
# rnrnav: RNR-Map++ localizer + particle filter; rnrmap-optim: RNR-Map's localizer for start and goal, then
# its render-and-optimise refinement (Table III's first row); odometry: dead reckoning from the true start
# (the trivial baseline), the goal localized as rnrnav does.
NAV_ENCODER_OF = {"rnrnav": "rnrmap++", "rnrmap-optim": "rnrmap", "odometry": "rnrmap++"}
