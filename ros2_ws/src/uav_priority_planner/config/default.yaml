# uav-priority-planner configuration: every parameter of the problem, with its
# default. null means "derived" (see the comment). Units are SI; positions are
# in the map frame (ENU, metres) unless named lat/lon.
origin:
  lat_deg: null  # origin latitude [deg]
  lon_deg: null  # origin longitude [deg]
  alt_m: 0.0  # origin ellipsoidal height [m]
buildings:
  level_height_m: 3.0  # height of one building:levels storey [m]
  default_height_m: 12.0  # height of a building with neither height nor building:levels [m]
  building_parts: true  # also import building:part features (OSM, GeoJSON), each its own obstacle
  cover_tolerance: 0.15  # extra footprint area a building's cuboids may add before it is split into more cuboids, as a fraction of its footprint area [-]
  max_cuboids_per_building: 8  # most cuboids covering one building [-]; 1: its minimum rotated rectangle
  mesh_up_axis: z  # up axis of mesh files (OBJ/STL/PLY/glTF): z (x east, y north) or y (x east, -z north: Blender glTF export)
  mesh_origin_lat_deg: null  # latitude of a mesh file's (0, 0, 0) [deg]; null: the map origin
  mesh_origin_lon_deg: null  # longitude of a mesh file's (0, 0, 0) [deg]; null: the map origin
uav:
  altitude_m: null  # service altitude in the map frame [m], within [min_altitude_m, max_altitude_m]; null: chosen by altitude_rule
  altitude_rule: ceiling  # altitude when altitude_m is null: "ceiling" (max_altitude_m, among the buildings) or "above_roofs" (tallest obstacle + altitude_margin_m, the paper's rule; an error if above the ceiling)
  altitude_margin_m: 10.0  # margin over the tallest obstacle of the "above_roofs" rule [m]
  max_altitude_m: 120.0  # ceiling: highest flight altitude in the map frame [m] (120 m in the EU, 400 ft in the US)
  min_altitude_m: 10.0  # floor: lowest flight altitude in the map frame [m] (take-off and landing at the station excepted)
  clearance_m: 5.0  # least distance from every obstacle, horizontally and vertically [m]
  service_levels: 2  # altitudes the UAV may serve from when altitude_m is null and altitude_rule is ceiling: the ceiling and, evenly spaced below it, down to just above every roof under the ceiling [-]
  transit_levels: 3  # flight levels for transit, from the lowest service altitude up to the ceiling, evenly spaced, when a building comes within the clearance of that altitude [-]
  speed_mps: 5.0  # constant flight speed [m/s]
  climb_mps: null  # vertical speed of climbs and descents [m/s]; null: the autopilot's climb speed, or speed_mps with autopilot 'none'
  autopilot: none  # time model of the plan: 'none' (the paper's constant speed) or the autopilot that flies it, 'ardupilot' or 'px4' (its accelerations, corners, climb, descent and landing; see core/flight_time.py)
  t_max_s: 2100.0  # flight time of a full battery, E_max / P_UAV [s]
station:
  lat_deg: null  # station latitude [deg]
  lon_deg: null  # station longitude [deg]
  x_m: null  # station east coordinate in the map frame [m]
  y_m: null  # station north coordinate in the map frame [m]
  z_m: null  # station height [m]; null: roof under it, else 0
link:
  carrier_frequency_hz: 140000000000.0  # carrier frequency [Hz]
  tx_power_w: 0.01  # transmit power [W]
  uav_antenna_gain_dbi: 15.03  # UAV 10x10 array gain [dBi]
  user_antenna_gain_dbi: 7.03  # user 5x5 array gain [dBi]
  bandwidth_hz: 1000000.0  # receiver noise bandwidth [Hz]
  noise_figure_db: 10.0  # receiver noise figure [dB]
  noise_temperature_k: 290.0  # receiver noise temperature [K]
  absorption_db_per_km: 0.9  # molecular absorption at the carrier [dB/km] (ITU-R P.676 water vapour at 140 GHz and 7.5 g/m3)
  ber_lowest_priority: 0.001  # required BER as w -> 0
  ber_highest_priority: 1.0e-06  # required BER at w = 1
service_area:
  grid_spacing_m: 5.0  # service-area grid spacing at the flight altitude [m]
  margin_m: null  # service points stay this far inside the exact service region, so that a vehicle that reaches a waypoint within its acceptance radius (2 m) still serves [m]; null: 3 m with a uav.autopilot, 0 with 'none' (the paper's points)
planner:
  method: default  # optimization method
  iw: 2.0  # priority exponent I_w of the objective sum(w^I_w t) [-]
  iterations: 200  # Algorithm 5/6 iterations I [-]
  order_solver: dp  # Algorithm 5/6 ordering of the chosen points: exact DP, or the paper's MILP (flow or big-M form, scipy HiGHS)
  time_limit_s: 60.0  # bound on the optimization [s]
  seed: 0  # random seed [-]
  en_route: true  # method 'default': after the search, serve users on the way where that lowers the objective (false: every user at a stop)
  en_route_spacing_m: 2.0  # sampling step along the path when looking for en-route service [m]
  exact_candidates: 3  # service points per user among which method 'exact' finds the optimum [-]
  fleet_runs: 1  # a fleet (uavs): independent runs of the fleet optimizer with seeds seed, seed + 1, ...; the best is kept; with planner.workers on Ray they run in parallel, in-process one after another, each with the whole time limit [-]
  workers: '0'  # where the coarse parallel work runs (the users' service areas in batches): 0 in-process, 'local' / 'local:N' a private Ray on this machine (loopback only), 'auto' the Ray cluster this machine has joined, 'ray://host:port' a Ray Client [-]
  ga:
    population: 100  # population size P [-]
    generations: 300  # number of generations G [-]
    crossover_rate: 0.9  # crossover probability p_c [-]
    mutation_rate: 0.1  # mutation probability p_m, per chromosome for the order and per point gene [-]
    elite: 2  # best individuals copied unchanged to the next generation [-]
    tournament: 3  # tournament size of the parent selection [-]
    lambda_: 0.1  # fitness factor lambda of the energy slack T_max - t_end (it also rewards short tours: keep it small next to the sum of w^I_w) [-]
    mu: 10000.0  # fitness reward mu per service point inside its area [s]
uavs: []  # the fleet: a list of vehicles, each {name, station: {...}, mavlink_url, sysid, and any uav key}; empty: one vehicle, uav and station
