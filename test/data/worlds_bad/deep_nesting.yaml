# deep_nesting: walls nested 100 levels deep (test/core/test_world_files.py).
# expect: line 16: YAML nested more than 64 levels deep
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
  safe: {}
  danger: {orange: -2}
walls: [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]
