"""XSPH velocity smoothing (Monaghan 1989; seed eq. 14).

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
