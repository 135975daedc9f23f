"""
Physical constants and the numeric tolerances of the core, each decided once here.

A tolerance says how close two values may be and still count as equal, touching or on a
boundary: a distance [m], or a fraction of a time, a length or an objective. Each has one
meaning and one constant (two of the same value but different meaning are two constants);
the modules import them from here. An algorithm's own parameters (sweep and iteration
counts, cache sizes, clip pads, the wall clearance) stay in their modules.

The compiled kernels read some of these as globals (``LOS_GRID_EDGE_CELLS`` in
geometry/los_kernel.py; ``MOVE_REL_TOL``, ``SWEEP_REL_TOL``, ``EXCESS_TOL_M`` in
optimize/kernels.py). numba freezes a global's value into the machine code when it compiles,
and its on-disk cache (``cache=True``) is keyed on the kernel's own source file, not on this
one: after changing such a value, touch the kernel module (or delete its ``__pycache__``
``*.nbi``/``*.nbc`` files), else a cached kernel keeps the old value.

Touching counts as blocked in both line-of-sight models, each with its own band:

- The LoS test (geometry/los.py, geometry/los_kernel.py) inflates every prism (a convex
  piece of a footprint, or a cuboid) by ``LOS_TOLERANCE_M`` on every side; a segment that
  meets the inflated closed prism is blocked, so contact, and a miss by less than 1e-6 m, is
  blocked.
- The exact service regions (regions.py) use the prisms as they are: a shadow is the set of
  UAV positions whose segment meets the closed prism, and a region's boundary (where the
  segment touches) is not served (``rasterize`` leaves out nodes within ``RASTER_EPS_M`` of
  it, ``first_entry`` steps inside). They share ``LOS_TOLERANCE_M`` only as the least wall
  clearance of a user. So the two agree except in a band of about ``LOS_TOLERANCE_M``
  (scaled by the shadow's projection onto the flight plane) around shadow boundaries.
- Where they could disagree the LoS test decides: the grid (service_area.py) re-checks the
  nodes within ``BOUNDARY_CHECK_M`` of a region's boundary with it, and the default solver
  keeps its points ``POINT_MARGIN_M`` inside a region and re-checks them with it.

Inflating the regions' prisms by ``LOS_TOLERANCE_M`` as well would give one band, but it
moves every shadow boundary, hence the refined service points and the plans (tried: 9 of
the 21 fixed-seed reference plans changed, most in the 6th digit of the objective, one by
6 %, the search taking another path), and the result would still be checked with the LoS
test; so the regions keep the exact prisms.
"""

#: Speed of light in vacuum [m/s].
SPEED_OF_LIGHT_MPS = 299_792_458.0
#: Boltzmann constant [J/K].
BOLTZMANN_J_PER_K = 1.380649e-23

# -- Line of sight ------------------------------------------------------------------------

#: Line-of-sight tolerance [m]. Every prism is inflated by this much before a segment is
#: tested against it, so a segment that touches a face, an edge or a corner (within rounding)
#: counts as blocked (see the module docstring for the service regions).
LOS_TOLERANCE_M = 1e-6
#: Extra growth of every prism in the compiled LoS prefilter only (grid cells, cell tops, the
#: clip to the obstacles' bounds) [m]; far above float64 rounding at city coordinates
#: (< 1e-9 m), so the prefilter never drops a pair that the exact test would find blocked.
LOS_PREFILTER_PAD_M = 1e-3
#: The grid walk visits every cell a segment passes within this many cell widths of [-]
#: (a segment exactly on a cell edge visits the cells on both sides).
LOS_GRID_EDGE_CELLS = 1e-6

# -- Service regions and grids ------------------------------------------------------------

#: Largest gap between a true service disk and its inscribed polygon [m]: the polygon never
#: claims a point farther than d_max and loses at most this band.
DISK_SAGITTA_M = 1e-4
#: Grid nodes this close to a region's boundary along their scanline count as outside [m]:
#: the boundary is not served; far below any grid spacing, above the crossings' rounding.
RASTER_EPS_M = 1e-10
#: Precision grid of the region overlay's fallback when GEOS fails on the exact
#: coordinates [m]: a nanometre changes no region that matters.
OVERLAY_SNAP_M = 1e-9
#: Grid nodes this close to an exact region's boundary are re-checked with the LoS test [m]:
#: wider than the band where the regions' and the LoS test's touching rules differ.
BOUNDARY_CHECK_M = 1e-3
#: The default solver's refined service points stay this far inside their exact region [m],
#: so they keep line of sight with room to spare (they are re-checked with the LoS test).
POINT_MARGIN_M = 0.01
#: An en-route service starts this far past where the path enters the user's region [m]:
#: the entry point itself is on the boundary, where the line of sight touches.
STEP_INSIDE_M = 0.01
#: Margin of service points inside their region when an autopilot flies the plan [m]
#: (``service_area.margin_m`` null): the acceptance radius of the mission's waypoints (2 m)
#: and 1 m of tracking error (an ArduCopter SITL flight passed a waypoint 1.07 m off, just
#: outside a region whose edge the point was on).
AUTOPILOT_SERVICE_MARGIN_M = 3.0
#: A flown track reaches a waypoint within its acceptance radius + this [m], lands on the
#: station within the same horizontally (PX4 SIH landed 0.40 to 1.41 m off it in six
#: flights) and within this of its height (PX4 SIH's altitude estimate was up to 1.16 m
#: above home after a touch-down).
FLOWN_TOLERANCE_M = 1.5

# -- Optimizer comparisons ----------------------------------------------------------------

#: A move of the local search or of the grid descent improves only if it lowers the objective
#: by more than this fraction of it [-]: float noise must not make moves cycle.
MOVE_REL_TOL = 1e-12
#: ... and, in the grid descent, by more than this much (weighted length [m]) too, for an
#: objective of 0.
MOVE_ABS_TOL = 1e-12
#: A sweep of the point refinement that lowers the objective by less than this fraction [-]
#: ends it: later sweeps would move the points by less than the regions' accuracy.
SWEEP_REL_TOL = 1e-7
#: Two tours' excesses over the length budget this close count as equal and the latency
#: decides (in the budget's unit: [m] in the local search, [s] between the default solver's
#: rounds).
EXCESS_TOL_M = 1e-9
#: A sum of leg times fits a bound (T_max, a MILP's time horizon) when it exceeds it by at
#: most this fraction of max(1 s, the bound) [-]: float noise of the summation.
TIME_REL_TOL = 1e-9
#: MILP arcs shorter than this fraction of the longest (or of 1 s) count as zero-length
#: [-]: coincident points, whose cycles the time rows cannot exclude (they get MTZ rows).
ZERO_ARC_REL_TOL = 1e-6
#: A direct return leg slower than the shortest way back by more than this gets a T_max row
#: of its own in the MILP [s] (the time matrix is not metric there).
NONMETRIC_TOL_S = 1e-12
#: A weight below this fraction of the total counts as zero in the MILP [-] (zero-weight
#: users could form subtours of the weight flow; a count flow is added).
ZERO_WEIGHT_REL_TOL = 1e-9

# -- Footprint covers, meshes, simplification --------------------------------------------

#: Smallest side of a cuboid [m]: a degenerate footprint (a line, a point) gets a thin, not
#: an empty, cuboid.
MIN_CUBOID_SIDE_M = 1e-3
#: Parts of a cut smaller than this fraction of the piece's area are slivers of the overlay,
#: merged back into a neighbour [-].
SLIVER_REL = 1e-9
#: A cut direction whose |cosine| with a rectangle axis is within this of 1 (or of 0) runs
#: along (or across) that axis [-], and is clipped as an axis-parallel cut.
AXIS_ALIGN_TOL = 1e-12
#: The parts of a cut tile the piece when their areas add up to its area within this
#: fraction ...
AREA_SUM_REL_TOL = 1e-9
#: ... plus this much [m^2] (GEOS can drop a part; rounding moves the sum a little).
AREA_SUM_ABS_M2 = 1e-12
#: A convex piece of a footprint may turn right at a vertex by at most this sine [-]:
#: straight to rounding (collinear vertices of the source footprint are kept).
CONVEX_SINE_TOL = 1e-9
#: A union of polygons is accepted when it covers every input grown by this fraction of the
#: inputs' extent [-]; it is also the snapping grid of the last attempt (checked within ten
#: grid cells).
UNION_REL_TOL = 1e-9
#: A mesh component whose height range is within this fraction of max(1 m, its top) is
#: flat [-] (no building).
MESH_FLAT_REL_TOL = 1e-9
#: A mesh triangle whose doubled footprint area is within this fraction of the component's
#: squared extent is degenerate (a wall seen from above) and left out of the footprint [-].
MESH_DEGENERATE_REL_TOL = 1e-12
#: The simplifier's height tolerance is widened by this fraction ...
SIMPLIFY_HEIGHT_REL_SLACK = 1e-12
#: ... plus this much [m], so a spread equal to the tolerance (to rounding) still merges.
SIMPLIFY_HEIGHT_SLACK_M = 1e-9
#: A merge within ``max_area_growth`` to rounding: the area limit is widened by this [m^2].
SIMPLIFY_AREA_SLACK_M2 = 1e-9

# -- Plans and missions -------------------------------------------------------------------

#: Two service events within this time [s] and this distance [m] of each other are one
#: waypoint of the plan (users served together at one stop, or on the way through it).
EVENT_MERGE_S = 1e-9
#: (see ``EVENT_MERGE_S``) [m].
EVENT_MERGE_M = 1e-9

#: A plan's first and last waypoints are the station when within this distance of it,
#: horizontally [m] (the plan writes them from the station's own coordinates).
STATION_MATCH_M = 1e-3
#: Float noise forgiven when an ArduPilot hold is rounded up to whole seconds [s]: a dwell of
#: 3 s that arithmetic made 3.0000000001 s holds 3 s, not 4.
HOLD_ROUNDING_EPS_S = 1e-6

# -- Safety and transit ---------------------------------------------------------------------

#: The clearance check (safety.py) forgives this much [m]: a leg whose clearance from an
#: obstacle is ``clearance_m`` less float noise is clear, one short of it by more is not.
SAFETY_TOLERANCE_M = 1e-6
#: The transit graph grows footprints by the clearance plus this much [m], and the service
#: points keep as far: paths along a grown edge keep the clearance with room over float
#: noise and over the check's tolerance.
TRANSIT_MARGIN_M = 0.01
#: The clearance check reports the closest obstacle of a plan when it is within this
#: distance of a leg [m]; farther ones are "more than" this.
CLEARANCE_REPORT_M = 100.0
