"""Fault detection, the recovery state machine, trajectory planning and inverse kinematics; supervisor
and planner nodes.
"""
