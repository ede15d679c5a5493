"""Plant simulator of the fault-tolerant manipulators: serial and five-bar plants on the models of
``ft_robot_models``, actuator, fault, brake and sensor models, simulator node.
"""
