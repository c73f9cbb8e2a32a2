"""Helpers for the tests: sample messages and helper processes."""
