# One convex piece of a building in the map frame (ENU, metres, REP 103): a vertical prism
# over a convex footprint polygon. A building's pieces tile its footprint and share its id.

# Id of the map feature (building) this piece belongs to, e.g. "way/12345"; repeats for each
# piece of the building.
string building_id
# Bottom and top heights [m]: 0 <= base_m < top_m <= 1000, finite.
float64 base_m
float64 top_m
# Footprint vertices [m]: x_m[i], y_m[i] is vertex i; at least 3, the same count in both,
# finite, counter-clockwise, convex (straight to rounding is accepted), the first not
# repeated at the end.
float64[] x_m
float64[] y_m
