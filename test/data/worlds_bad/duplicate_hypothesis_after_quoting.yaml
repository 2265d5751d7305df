# duplicate_hypothesis_after_quoting: a malformed world file (test/core/test_world_files.py).
# expect: duplicate hypothesis name '1'
grid: |
  . . #
  . o g
legend:
  ".": {feature: white}
  o: {feature: orange, color: "#f28e2b"}
  g: {feature: goal, absorbing: true, label: G}
  "#": {wall: true}
start: [0, 0]
rewards: {white: 0, orange: 0, goal: 10}
hypotheses:
  1: {}
  '1': {orange: -2}
