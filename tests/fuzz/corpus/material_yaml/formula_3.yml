DATA:
  - type: formula 3
    wavelength_range: [0.35, 0.85]
    coefficients: [5.9, 0.2, -2, 0.01, 2]
