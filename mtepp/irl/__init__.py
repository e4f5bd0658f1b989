"""The learner: integral reinforcement learning of each robot's value (eqs. 16-20) and the team's
controller (value bases, policy iteration, configuration, the per-robot learner, the single-robot
and team controllers, the pairwise conflict value).
"""
