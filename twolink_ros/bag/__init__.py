"""
rosbag2 bags written and read with ``rosbags`` (no rosbag2 needed).

``writer`` and ``reader`` do not import rclpy, so reports and offline tools can read a
recording without a ROS install; ``qos`` converts between rclpy and rosbags QoS.
"""
