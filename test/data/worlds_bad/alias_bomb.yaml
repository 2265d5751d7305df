# alias_bomb: a YAML alias bomb (9^9 nodes once expanded) in a 1 KB file (test/core/test_world_files.py).
# expect: once its aliases are expanded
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
description: [&a [x, x, x, x, x, x, x, x, x], &b [*a, *a, *a, *a, *a, *a, *a, *a, *a], &c [*b, *b, *b, *b, *b, *b, *b, *b, *b], &d [*c, *c, *c, *c, *c, *c, *c, *c, *c], &e [*d, *d, *d, *d, *d, *d, *d, *d, *d], &f [*e, *e, *e, *e, *e, *e, *e, *e, *e], &g [*f, *f, *f, *f, *f, *f, *f, *f, *f], &h [*g, *g, *g, *g, *g, *g, *g, *g, *g], &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]]
