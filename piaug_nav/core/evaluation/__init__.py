"""Evaluation of dynamics model files as in the paper (V-A..V-C).

Errors averaged over the horizon, per velocity domain (Fig. 4) and per (V, Theta, Psi)
subgroup (Fig. 5), written as Markdown and CSV tables and PNG figures.
"""
