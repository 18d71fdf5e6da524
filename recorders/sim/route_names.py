"""The simulator's route names, which the command line needs before the routes' heavy imports (cv2)."""

ROUTES = ("survey", "random", "landmarks", "views")
