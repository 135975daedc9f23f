"""Trajectory optimizers over users' service areas."""
