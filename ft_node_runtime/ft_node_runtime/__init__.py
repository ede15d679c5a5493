"""The node runtime of the graph: the node base class and its run loop with the teardown watchdog
(``node_common``), the lockstep protocol's node side (``lockstep``, ``foreign_guard``), the in-process
bus of the composed layout (``local_bus``) and the one clock of a process's nodes (``shared_clock``).
Uses rclpy; below the node packages, above the contract (``ft_msgs_py``).
"""
