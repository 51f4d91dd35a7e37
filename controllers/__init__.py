"""Controllers: the driver baselines, and NARMA-L2 (seed 000)."""
