"""Keypoints, the Neural Interaction Engine, visual encoders, policies and the model zoo."""
