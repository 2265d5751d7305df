name: café
grid: |
  . g
