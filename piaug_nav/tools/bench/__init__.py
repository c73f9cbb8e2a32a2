"""Benchmarks behind ``piaug bench``; one module per benchmark (see commands/bench.py)."""
