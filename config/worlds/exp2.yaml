# Experiment 2 of Ho et al. (NIPS 2016): teaching feature-based reward functions.
#
# Format (every world file):
#   grid        rows of legend symbols, TOP row first, symbols separated by spaces.
#               Cells are (x, y) with (0, 0) the LOWER-LEFT cell.
#   legend      symbol -> {feature, color, absorbing, wall, label}. Cells of one feature share a reward.
#               `absorbing: true` ends the episode on entering; `wall: true` cells cannot be entered.
#   start       [x, y] of the start cell.
#   walls       optional extra wall cells [[x, y], ...]; absorbing: optional extra absorbing cells.
#   rewards     default reward per feature, received on ENTERING a cell of that feature.
#   hypotheses  name -> {feature: reward} overriding the defaults; one reward function each, in order.
#   discount    default 0.99.
# Actions are ^ v < >; a move off the grid or into a wall is unavailable (not a stay-in-place).
name: exp2
description: >
  The colored-tile grid of Experiment 2. White is safe (0), the yellow goal ends the episode with +10,
  and each of orange, purple and cyan is either safe (0) or dangerous (-2). Hypotheses are named by a
  code over (orange, purple, cyan): o = safe, x = dangerous.
grid: |
  . o o o o .
  . o p p p .
  . o p c c y
  . o p p c .
  . c c c c .
legend:
  ".": {feature: white, color: "#f7f7f7"}
  o: {feature: orange, color: "#f28e2b"}
  p: {feature: purple, color: "#9b6fc3"}
  c: {feature: cyan, color: "#5fc6d6"}
  y: {feature: goal, color: "#f5d53f", absorbing: true}
start: [0, 2]
rewards: {white: 0, orange: 0, purple: 0, cyan: 0, goal: 10}
hypotheses:
  ooo: {}
  oox: {cyan: -2}
  oxo: {purple: -2}
  oxx: {purple: -2, cyan: -2}
  xoo: {orange: -2}
  xox: {orange: -2, cyan: -2}
  xxo: {orange: -2, purple: -2}
  xxx: {orange: -2, purple: -2, cyan: -2}
discount: 0.99
