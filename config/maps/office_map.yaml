# A 20 m x 15 m office made for this package (benchmarks/make_maps.py office), as nav2's map_saver writes
# maps: 254 free, 0 occupied, 205 unknown. The map frame's (0, 0) is 1 m in from the lower-left corner.
image: office_map.pgm
resolution: 0.05
origin: [-1.0, -1.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
