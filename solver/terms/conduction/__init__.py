"""Heat conduction (Cleary & Monaghan 1999; seed eqs. 22-25).

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
