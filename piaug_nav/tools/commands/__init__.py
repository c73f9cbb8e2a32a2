"""Subcommands of the ``piaug`` CLI: one module each with ``add_arguments`` and ``run``.

A module imports heavy libraries (torch, rosbags) inside ``run`` so that ``piaug --help``
stays fast.
"""
