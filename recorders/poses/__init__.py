"""Pose recovery for recorded sessions: ORB-style RGB-D odometry with loop closure, pycolmap refinement."""
