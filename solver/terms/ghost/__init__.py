"""Ghost SPH (Schechter & Bridson 2012; seed section 3.2.2).

`params.py` is what the shot sees (taichi-free); `term.py` is the Taichi implementation."""
