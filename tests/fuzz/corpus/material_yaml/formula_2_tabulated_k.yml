DATA:
  - type: formula 2
    wavelength_range: 0.3 0.9
    coefficients: 0 1.2 0.01 0.3 0.05
  - type: tabulated k
    data: |
        0.30 0.10
        0.60 0.02
        0.90 0.00
