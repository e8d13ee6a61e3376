"""Built-in scenario files (TOML) shipped with hybrid_grasp."""
