DATA:
  - type: formula 5
    wavelength_range: 0.4 0.8
    coefficients: 2.3 0.02 -2 0.001 -4
