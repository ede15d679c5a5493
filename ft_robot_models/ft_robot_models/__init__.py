"""Robot models of the fault-tolerant manipulators: URDFs, Pinocchio and reduced models, the serial robot,
the five-bar's closed-chain model, planar kinematics, the model interface shared by the plants, the
controller and the planner, and the scenario's model error. Pure: no ROS.
"""
