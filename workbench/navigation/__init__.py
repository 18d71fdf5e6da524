"""Image-goal navigation on RNR-Map++: the planning grid, the planner, and the closed loop on a Robot."""
