"""System files the tests share, as text: one definition each, extended by appending lines (the last
table in each is the tether's, so tether keys can be appended).

DUMBBELL: two bodies (1000 kg below, 100 kg above) on a 1 km tether (1e-3 kg/m, EA 1e5 N), on a
circular orbit of radius 6,900 km; one mode per direction.
"""

DUMBBELL = """
name = "two"
[orbit]
radius = 6.9e6
[[bodies]]
mass = 1000.0
[[bodies]]
mass = 100.0
[[tethers]]
length = 1.0e3
density = 1.0e-3
axial_stiffness = 1.0e5
"""

RIGID = "modes = { longitudinal = 0, in_plane = 0, out_of_plane = 0 }\n"  # a tether key: append to DUMBBELL
REELED = 'length_control = "tension"\n'  # a tether key
