# An office floor plan (config/maps/office_map.yaml, 20 m x 15 m at 0.05 m), read as a map world
# (docs/maps.md): 1 m cells, regions in map-frame metres, later regions win.
#
# Rooms: open-plan office in the north (carpet in the middle, desks), meeting room north-east, a corridor
# (y 5..8 m) with a wet patch across it, the kitchen (tiles) and the lab with the charging dock in the
# south, an unscanned store room (unknown: blocked). The robot starts in the open plan's north-west corner.
# Hypotheses are named by a code over (carpet, tiles, wet floor): o = fine, x = to avoid (-2).
name: office
description: >
  A 20 x 15 m office at 1 m cells. The robot starts in the open plan's north-west corner and docks in the
  lab. Carpet, kitchen tiles and a wet floor patch are each either fine (0) or to be avoided (-2); the
  code over (carpet, tiles, wet) names the hypothesis.
map: ../maps/office_map.yaml
cell_size: 1.0
features:
  floor: {color: "#f7f7f7"}
  carpet: {color: "#9b6fc3"}
  tiles: {color: "#5fc6d6"}
  wet: {color: "#3b7dd8"}
  dock: {color: "#f5d53f", absorbing: true, label: D}
regions:
  - {feature: carpet, polygon: [[2.0, 9.0], [10.0, 9.0], [10.0, 11.0], [2.0, 11.0]]}
  - {feature: tiles, polygon: [[6.0, 0.0], [12.0, 0.0], [12.0, 5.0], [6.0, 5.0]]}
  - {feature: wet, polygon: [[7.0, 5.0], [9.0, 5.0], [9.0, 8.0], [7.0, 8.0]]}
  - {feature: dock, polygon: [[16.0, 0.0], [17.0, 0.0], [17.0, 1.0], [16.0, 1.0]]}
start_m: [0.5, 12.5]
rewards: {floor: 0, carpet: 0, tiles: 0, wet: 0, dock: 10}
hypotheses:
  ooo: {}
  oox: {wet: -2}
  oxo: {tiles: -2}
  oxx: {tiles: -2, wet: -2}
  xoo: {carpet: -2}
  xox: {carpet: -2, wet: -2}
  xxo: {carpet: -2, tiles: -2}
  xxx: {carpet: -2, tiles: -2, wet: -2}
discount: 0.99
