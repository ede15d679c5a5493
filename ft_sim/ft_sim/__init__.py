"""Plant simulator of the fault-tolerant manipulators: URDF models, Pinocchio dynamics, actuator,
fault, brake and sensor models, simulator node.
"""
