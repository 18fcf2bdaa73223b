"""ROS 2 glue shared by the nodes: QoS, message conversion, parameters, the node runtime.

Everything that imports rclpy lives here or in the node modules; the cores do not.
"""
