"""Physical constants, SI, defined once for every layer (solver, validation, render, export)."""

ZERO_CELSIUS = 273.15  # K at 0 °C
STEFAN_BOLTZMANN = 5.670374419e-8  # W m^-2 K^-4 (CODATA 2018)
