"""Physical constants and the geometric tolerances of the core, each decided once here."""

#: Speed of light in vacuum [m/s].
SPEED_OF_LIGHT_MPS = 299_792_458.0
#: Boltzmann constant [J/K].
BOLTZMANN_J_PER_K = 1.380649e-23

#: Line-of-sight tolerance [m]. Every obstacle is inflated by this much before a segment is
#: tested against it, so a segment that touches a face, an edge or a corner (within rounding)
#: counts as blocked. This is the one place where "touching is blocked" is decided.
LOS_TOLERANCE_M = 1e-6
