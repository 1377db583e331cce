"""Radiation from the shot's [[heat_sources]] (seed eq. 19).

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
