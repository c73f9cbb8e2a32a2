"""Closed-loop experiments through the node graph: the figure-8 runner, metrics, plots."""
