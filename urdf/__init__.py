"""Hand models (URDF) shipped with hybrid_grasp."""
