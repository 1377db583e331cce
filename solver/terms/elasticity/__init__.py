"""Corotated linear SPH elasticity of solid particles.

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
