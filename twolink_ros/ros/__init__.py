"""Thin rclpy shells over the core: topics, QoS, conversions and one node per role."""
