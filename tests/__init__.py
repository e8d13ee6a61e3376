"""The test suite of hybrid_grasp (a package, so that its helpers import as ``tests.<module>``)."""
