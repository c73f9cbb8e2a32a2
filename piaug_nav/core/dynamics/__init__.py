"""Dynamics models: the extended KBM (Eq. 1), the PIAug network, state conversions, model files.

``docs/conventions.md`` fixes the state layouts and the model-file contract that every module
here follows.
"""
