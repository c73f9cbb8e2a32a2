"""The tools: the ``piaug`` CLI, experiments, the replay runner, benchmarks, harnesses, demo.

They start the nodes as processes (``supervisor``) and call the core; nothing imports them.
"""
