"""Local situation awareness core: multi-target tracking and closest-approach assessment (no rclpy)."""
