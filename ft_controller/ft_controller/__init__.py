"""Computed-torque + PID controller with its own (erroneous) model, torque distribution, controller
node.
"""
