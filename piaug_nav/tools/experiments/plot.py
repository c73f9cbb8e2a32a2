"""Trajectory plot of figure-8 runs (matplotlib, Agg): course, waypoints, goal circles, runs."""

import pathlib
from typing import Sequence

import numpy as np

from piaug_nav.core.fileio import atomic_path


def plot_runs(path, title: str, course: np.ndarray, waypoints: np.ndarray,
              radius: Sequence[float], trajectories: Sequence[np.ndarray],
              labels: Sequence[str]) -> pathlib.Path:
    """Save a PNG of the course line, waypoints with goal circles and each run's (N, 2) path."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    from matplotlib.patches import Circle
    fig, ax = plt.subplots(figsize=(6.5, 8.0), dpi=110)
    closed = np.vstack([course, course[:1]])
    ax.plot(closed[:, 0], closed[:, 1], color='0.75', lw=6, solid_capstyle='round',
            label='course', zorder=1)
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(waypoints),))
    closed_course = len(waypoints) > 1 and np.allclose(waypoints[0, :2], waypoints[-1, :2])
    for i, (p, r) in enumerate(zip(waypoints, radius)):
        ax.add_patch(Circle(p[:2], r, fill=False, ls='--', color='tab:green', lw=1, zorder=2))
        if closed_course and i == len(waypoints) - 1:
            continue  # Finish is Start: one label
        name = 'S/F' if closed_course and i == 0 else _name(i, len(waypoints))
        ax.annotate(name, p[:2], fontsize=7, ha='center', va='center', zorder=4)
    ax.plot(waypoints[:, 0], waypoints[:, 1], 'x', color='tab:green', ms=5, zorder=3,
            label='waypoints (goal circles)')
    for xy, label in zip(trajectories, labels):
        ax.plot(xy[:, 0], xy[:, 1], lw=1.4, label=label, zorder=5)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m, odom)')
    ax.set_ylabel('y (m, odom)')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='upper right')
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format='png', bbox_inches='tight')
    plt.close(fig)
    return path


def _name(i: int, n: int) -> str:
    return 'S' if i == 0 else 'F' if i == n - 1 else f'G{i}'
