"""Melting, setting and evaporation from the enthalpy.

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
