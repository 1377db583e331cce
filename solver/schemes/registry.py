"""Every pressure scheme by name (the shot's solver.scheme)."""

from .dfsph import Dfsph
from .wcsph import Wcsph

SCHEMES = {
    "wcsph": Wcsph,  # seed eq. 10 EOS
    "dfsph": Dfsph,
}  # Bender & Koschier 2015/2017, divergence-free + constant density
