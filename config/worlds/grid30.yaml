# A 30 x 30 colored-tile world for showing at scale: 4 colored features, 16 hypotheses, walls.
#
# Same format as exp2.yaml (grid top row first, (0, 0) the lower-left cell, reward on entering a cell).
# Two long walls (y = 10 with a gap at x >= 24, y = 20 with a gap at x <= 5) make a serpentine: from the
# start (1, 1) the route runs right along the bottom band, up through the right gap, left along the
# middle band, up through the left gap and right to the goal (28, 28); the shortest path is 92 actions.
# Each band has one patch of each color; every patch can be crossed or walked around, so a doer who
# knows a color is dangerous detours and one who knows it is safe cuts through. White is always safe
# (0), the yellow goal ends the episode with +10, each of orange, purple, cyan and green is either safe
# (0) or dangerous (-2): 2^4 = 16 hypotheses, named by a code over (orange, purple, cyan, green),
# o = safe, x = dangerous. Exact enumeration cannot finish here: there are 2.4e19 complete paths of at
# most 92 actions and 6.6e59 of at most 138 (the belief planner's automatic l_max ceiling), and with the paper's
# p_min = 1e-6 none is kept at all (every path to the goal has doing probability far below it). The
# belief-space planner (pedirl_ros/core/belief_planner.py) shows here in about a second.
name: grid30
description: >
  30 x 30 serpentine of white, orange, purple, cyan and green tiles with two long walls. White is safe
  (0), the yellow goal ends the episode with +10, and each of orange, purple, cyan and green is either
  safe (0) or dangerous (-2). Hypotheses are codes over (orange, purple, cyan, green): o = safe, x =
  dangerous.
grid: |
  . . . . . . . . . . # . g g g g . . . . . . . o o o o . . .
  . . . . . . . . . . # . g g g g . . . . . . . o o o o . y .
  . . . . . . . . . . # . g g g g . . . . . . . o o o o . . .
  . . . . . . c c c c . . g g g g . . . . . . . o o o o . . .
  . . . . . . c c c c . . g g g g . . p p p p . o o o o . . .
  . . . . . . c c c c . . g g g g . . p p p p . . . . . . . .
  . . . . . . c c c c . . . . . . # . p p p p . . . . . . . .
  . . . . . . c c c c . . . . . . # . p p p p . . . . . . . .
  . . . . . . c c c c . . . . . . # . p p p p . . . . . . . .
  . . . . . . # # # # # # # # # # # # # # # # # # # # # # # #
  . p p p p . . . . . . . o o o o . . . . . . . . . . . . . .
  . p p p p . . . . . . . o o o o . . . . . . . . . . . . . .
  . p p p p . . . . . . . o o o o . . . . . . . . . . . . . .
  . p p p p . . . . . . . o o o o . . g g g g . . . . . . . .
  . p p p p . c c c c . . o o o o . . g g g g . . . . . . . .
  . . . . . . c c c c . . o o o o . . g g g g . . . . . . . .
  . . . . . . c c c c . . . . . . . . g g g g . . . . . . . .
  . . . . . . c c c c . . . . . . . . g g g g . . . . . . . .
  . . . . . . c c c c . . . . . . . . g g g g . . . . . . . .
  # # # # # # # # # # # # # # # # # # # # # # # # . . . . . .
  . . . . . . . . . . . . p p p p . . . . . . . . g g g g . .
  . . . . . . . . . . . . p p p p . . . . . . . . g g g g . .
  . . . . . . . . . . . . p p p p . . . . . . . . g g g g . .
  . . . . . o o o o . . . p p p p . . . . . . . . g g g g . .
  . . . . . o o o o . . . p p p p . . c c c c . . g g g g . .
  . . . . . o o o o . . . p p p p . . c c c c . . g g g g . .
  . . . . . o o o o . . . p p p p . . c c c c . . . . . . . .
  . . . . . o o o o . . . . . . . . . c c c c . . . . . . . .
  . . . . . o o o o . . . . . . . . . c c c c . . . . . . . .
  . . . . . o o o o . . . . . . . . . c c c c . . . . . . . .
legend:
  ".": {feature: white, color: "#f7f7f7"}
  o: {feature: orange, color: "#f28e2b"}
  p: {feature: purple, color: "#9b6fc3"}
  c: {feature: cyan, color: "#5fc6d6"}
  g: {feature: green, color: "#59a14f"}
  y: {feature: goal, color: "#f5d53f", absorbing: true}
  "#": {wall: true}
start: [1, 1]
rewards: {white: 0, orange: 0, purple: 0, cyan: 0, green: 0, goal: 10}
hypotheses:
  oooo: {}
  ooox: {green: -2}
  ooxo: {cyan: -2}
  ooxx: {cyan: -2, green: -2}
  oxoo: {purple: -2}
  oxox: {purple: -2, green: -2}
  oxxo: {purple: -2, cyan: -2}
  oxxx: {purple: -2, cyan: -2, green: -2}
  xooo: {orange: -2}
  xoox: {orange: -2, green: -2}
  xoxo: {orange: -2, cyan: -2}
  xoxx: {orange: -2, cyan: -2, green: -2}
  xxoo: {orange: -2, purple: -2}
  xxox: {orange: -2, purple: -2, green: -2}
  xxxo: {orange: -2, purple: -2, cyan: -2}
  xxxx: {orange: -2, purple: -2, cyan: -2, green: -2}
discount: 0.99
