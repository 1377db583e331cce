"""Stefan-Boltzmann emission of surface particles (seed eqs. 20-21).

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
