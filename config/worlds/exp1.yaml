# Experiment 1 of Ho et al. (NIPS 2016): teaching goal-based reward functions.
# (The world file format is documented at the top of exp2.yaml and in the README.)
#
# ASSUMPTION: the paper does not publish the exact grid of Figure 1. This layout was chosen to fit its
# description: the start S on the bottom row, `#` in the lower-right corner, `&` up and to the right of the
# start, so that `&` can be reached "up-then-right" (^^>>, entering & from the left) or "right-then-up"
# (>>^^, entering from below, whose first moves are also consistent with #), and `%` placed so that it can
# be entered from above (Section 3.2 codes that entrance as "showing" on % trials): `%` is the lower-left
# corner, next to the start, reached directly by `<` or, showing, by `^<v`.
# Among all layouts of up to 5x5 that fit that description it was picked (by an exhaustive search at the
# Figure 1 parameters lambda=2, alpha=1, p_min=1e-6, l_max=4, complete trajectories) for the largest
# effects of showing on both goals:
#   &: [P_showing(^^>>|&) / P_showing(>>^^|&)] / [P_doing(^^>>|&) / P_doing(>>^^|&)] = 2.54;
#   %: P(enter % from above | %) is 0.25 when showing against 0.07 when doing.
# Doing prefers right-then-up 2.54 : 1; showing ties the two routes, because entering & is already
# nearly decisive for the observer. Keeping trajectories cut off at l_max (the --cutoff option) does not
# change that ratio here (both routes are complete within l_max), so complete trajectories are shipped.
# All three goals end the episode under every hypothesis; only the hypothesis's own goal pays +10.
name: exp1
description: >
  Three possible terminal goals, %, # and &; one hypothesis per goal (reward +10 on entering it, 0
  elsewhere; every goal is absorbing). Start S at (1, 0), % at (0, 0), # at (4, 0), & at (3, 2). The layout is an assumption (see the file).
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
