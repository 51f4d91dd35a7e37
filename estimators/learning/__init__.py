"""Machinery shared by the trained estimators (not estimators themselves).

``network`` (the seed-001 feedforward network: numpy inference, split,
scores), ``train`` and ``lm`` (Levenberg-Marquardt training in numpy, with the same
bits on every machine: ``mjslip.reproducible``; imported only when something is trained),
``model_dir`` (a trained model on disk, without pickle) and ``episodes`` (training data
from sweeps).
"""
