# A 2x2 world small enough to compute the observer by hand (test_analyze.py).
#   b g      start s = (0, 0); a = (1, 0); b = (0, 1); the goal g = (1, 1) ends the episode with +4.
#   s a      a_bad: entering a costs 2; b_bad: entering b costs 2. Discount 0.5.
name: corner2x2
grid: |
  b g
  s a
legend:
  s: {feature: white, color: "#f7f7f7"}
  a: {feature: apple, color: "#e15759"}
  b: {feature: berry, color: "#4e79a7"}
  g: {feature: goal, color: "#f5d53f", absorbing: true, label: "G"}
start: [0, 0]
rewards: {white: 0, apple: 0, berry: 0, goal: 4}
hypotheses:
  a_bad: {apple: -2}
  b_bad: {berry: -2}
discount: 0.5
