"""mjslip: a physical vehicle testbed on MuJoCo."""

__version__ = "0.1.0"
