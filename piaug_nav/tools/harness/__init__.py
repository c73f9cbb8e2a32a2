"""Evaluation harnesses on the simulator's ground truth (``python -m``): mapping and the KBM."""
