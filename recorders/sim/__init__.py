"""A simulated Jackal with a Kinect v1 in textured indoor worlds, recording sessions like the real robot."""
