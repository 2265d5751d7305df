# legend_not_mapping: a malformed world file (test/core/test_world_files.py).
# expect: field 'legend'
grid: |
  . . #
  . o g
legend: [".", o, g]
start: [0, 0]
rewards: {white: 0, orange: 0, goal: 10}
hypotheses:
  safe: {}
  danger: {orange: -2}
