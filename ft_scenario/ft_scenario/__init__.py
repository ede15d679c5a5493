"""The typed scenario: schema, defaults, validation, ``--set`` overrides, YAML 1.2 numbers. Pure (no ROS)."""
