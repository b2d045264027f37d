# n and k from separate entries over overlapping ranges
DATA:
  - type: tabulated n
    data: |
        0.35 2.9
        0.50 2.6
        0.80 2.5
  - type: tabulated k
    data: |
        0.40 0.5
        0.90 0.1
