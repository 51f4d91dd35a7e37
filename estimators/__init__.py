"""Neural estimators of slip and sideslip (seed 001)."""
