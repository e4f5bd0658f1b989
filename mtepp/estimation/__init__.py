"""Estimates from what the robots sense: the medium's velocity and the disturbance observer."""
