# Experiment 1 of Ho et al. (NIPS 2016): teaching goal-based reward functions.
# (The world file format is documented at the top of exp2.yaml and in docs/model.md.)
#
# GOAL READING: "Consider a grid with three possible terminal goals" (Section 3) does not say whether, to an
# agent whose goal is &, the cells % and # end the episode too. This file uses `goal_reading: own`: under
# each hypothesis only its own goal is absorbing and the other two are ordinary cells to that doer (Q*,
# Eq. 2), so a path ending at # stays possible evidence for & (the product of its steps). Only under this
# reading does the paper's mechanism operate ("right-then-up has more actions consistent with the goal being
# #"): `pedirl reproduce exp1` shows both readings side by side. At Figure 1's parameters (lambda=2,
# alpha=1, p_min=1e-6, l_max=4) on this layout:
#   reading  P_show(^^>>)/P_show(>>^^)  P_do(^^>>)/P_do(>>^^)  show/do
#   all      0.998 (does not prefer)    0.392                  2.54
#   own      1.035 (prefers, as the paper says)  0.576         1.80
# Under "own" entering & is no longer decisive (P_obs(& | ^^>>) = 0.40), which the paper's "entering a goal
# is already highly diagnostic" does not fit; under "all" it is (0.99) but showing ties the routes. Neither
# reading gives both (docs/model.md, readings of the paper).
#
# LAYOUT (an assumption: the paper does not publish Figure 1's grid). Start S on the bottom row, # in the
# lower-right corner, & up and to the right of S (up-then-right ^^>> enters it from the left, right-then-up
# >>^^ from below after moving along #'s row), % next to S on its row so that it can be entered directly
# from the side or, showing, from above (Section 3.2's coding). This layout was first picked, under the "all"
# reading, as the one with the largest showing/doing ratio among the layouts that fit that description: a
# choice by the size of an effect. Under the "own" reading it was re-examined and NOT picked again by the
# effect; it is kept as it is (its empty top row leaves room for Figure 1d's loop). How typical its effect
# is (`.venv/bin/python benchmarks/exp1_layouts.py`, every layout of at most 5x5 that fits the description,
# Figure 1's parameters):
#   % on S's row (43 layouts):     "own": showing prefers ^^>> in 31, median ratio 1.016, max 1.063
#                                  "all": 17, median 0.999, max 1.002
#   % anywhere left of S, not top row (120): "own": 54, median 0.998; "all": 53, median 0.999
#   the smallest layout (5 x 3, this one without its top row): "own" 1.044, "all" 0.996
# So the paper's direction under "own" is the common case when % shares S's row, not a property of every
# layout, and the effect is small in every layout (at most 6%).
name: exp1
description: >
  Three possible terminal goals, %, # and &; one hypothesis per goal (reward +10 on entering it, 0
  elsewhere; under each hypothesis only its own goal is absorbing, goal_reading own). Start S at (1, 0), % at (0, 0), # at (4, 0), & at (3, 2). The layout is an assumption (see the file).
grid: |
  . . . . .
  . . . & .
  . . . . .
  % S . . #
legend:
  ".": {feature: white, color: "#f7f7f7"}
  S: {feature: white, color: "#f7f7f7", label: S}
  "%": {feature: goal_pct, color: "#e15759", absorbing: true, label: "%"}
  "#": {feature: goal_hash, color: "#4e79a7", absorbing: true, label: "#"}
  "&": {feature: goal_amp, color: "#59a14f", absorbing: true, label: "&"}
start: [1, 0]
rewards: {white: 0, goal_pct: 0, goal_hash: 0, goal_amp: 0}
hypotheses:
  "%": {goal_pct: 10}
  "#": {goal_hash: 10}
  "&": {goal_amp: 10}
discount: 0.99
goal_reading: own   # or all: every goal ends the episode under every hypothesis (see the top of this file)
