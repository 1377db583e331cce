"""Explicit or implicit viscosity with μ(T) from the material table.

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
