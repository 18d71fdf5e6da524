"""Kinect v1: the libfreenect binding, its geometry, fakenect dumps and USB checks."""
