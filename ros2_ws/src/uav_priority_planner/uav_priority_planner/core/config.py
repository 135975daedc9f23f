"""
The problem's parameters, in one documented YAML config (defaults below; README lists them).

``load_config(path, overrides)`` reads the YAML file, applies dotted overrides (from CLI
flags or ROS parameters) and validates everything, naming any bad key.
"""

import dataclasses
from dataclasses import dataclass, field
import re
from typing import Any, Optional

import yaml

from .constants import AUTOPILOT_SERVICE_MARGIN_M, BOLTZMANN_J_PER_K
from .errors import ConfigError, InvalidInputError
from .flight_time import AUTOPILOTS, FlightDynamics
from .frames import GeodeticOrigin
from .settings import check_fields, flatten, from_mapping, param, unflatten

#: Names of the optimization methods the planner knows.
METHODS = ('default', 'alg6', 'alg5', 'ga', 'exact')
#: How Algorithms 5 and 6 order a set of fixed points.
ORDER_SOLVERS = ('dp', 'milp_flow', 'milp_bigm')

#: How the service altitude is chosen when uav.altitude_m is null.
ALTITUDE_RULES = ('ceiling', 'above_roofs')


#: What ``planner.workers`` accepts, for error messages.
WORKER_SPEC_FORMS = "0 (in-process), 'local', 'local:N' (N >= 1), 'auto' or 'ray://host:port'"

_LOCAL_WORKERS = re.compile(r'local(?::(\d+))?')
_RAY_CLIENT = re.compile(r'ray://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})')


def parse_workers(spec: Any, key: str = 'planner.workers') -> tuple:
    """
    Validate a worker spec.

    Parameters
    ----------
    spec
        0 (or '0'), 'local', 'local:N', 'auto' or 'ray://host:port'.
    key
        Name of the setting, for the error message.

    Returns
    -------
    tuple
        (kind, cpus, address): kind is 'inline', 'local', 'auto' or 'client'; cpus the
        CPU count asked for ('local:N'; None otherwise); address the Ray address (None for
        'inline' and 'local').

    Raises
    ------
    ConfigError
        On anything else, naming the key and the bad value.

    """
    if isinstance(spec, str):
        text = spec.strip()
        if text == '0':
            return 'inline', None, None
        local = _LOCAL_WORKERS.fullmatch(text)
        if local:
            cpus = None if local.group(1) is None else int(local.group(1))
            if cpus is not None and cpus < 1:
                raise ConfigError(f'{key}: {spec!r} asks for {cpus} CPUs; expected '
                                  f'{WORKER_SPEC_FORMS}')
            return 'local', cpus, None
        if text == 'auto':
            return 'auto', None, 'auto'
        client = _RAY_CLIENT.fullmatch(text)
        if client and 1 <= int(client.group(2)) <= 65535:
            return 'client', None, text
    elif isinstance(spec, int) and not isinstance(spec, bool) and spec == 0:
        return 'inline', None, None
    raise ConfigError(f'{key}: {spec!r} is not a worker spec; expected {WORKER_SPEC_FORMS}')


@dataclass(frozen=True)
class BuildingsConfig:
    """How map files become obstacles."""

    level_height_m: float = param(3.0, 'height of one building:levels storey [m]', 0.0, 20.0, True)
    default_height_m: float = param(
        12.0, 'height of a building with neither height nor building:levels [m]', 0.0, 1000.0,
        True)
    building_parts: bool = param(
        True, 'also import building:part features (OSM, GeoJSON), each its own obstacle')
    cover_tolerance: float = param(
        0.15, "extra footprint area a building's cuboids may add before it is split into more "
        'cuboids, as a fraction of its footprint area [-]', 0.0, 100.0)
    max_cuboids_per_building: int = param(
        8, 'most cuboids covering one building [-]; 1: its minimum rotated rectangle', 1, 1000)
    mesh_up_axis: str = param(
        'z', 'up axis of mesh files (OBJ/STL/PLY/glTF): z (x east, y north) or y (x east, '
        '-z north: Blender glTF export)', choices=('z', 'y'))
    mesh_origin_lat_deg: Optional[float] = param(
        None, "latitude of a mesh file's (0, 0, 0) [deg]; null: the map origin", -90.0, 90.0)
    mesh_origin_lon_deg: Optional[float] = param(
        None, "longitude of a mesh file's (0, 0, 0) [deg]; null: the map origin", -180.0,
        180.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if (self.mesh_origin_lat_deg is None) != (self.mesh_origin_lon_deg is None):
            raise ConfigError('buildings: give both mesh_origin_lat_deg and mesh_origin_lon_deg,'
                              ' or neither')


@dataclass(frozen=True)
class OriginConfig:
    """Geodetic origin of the local frame; all null: the centre of the map's bounding box."""

    lat_deg: Optional[float] = param(None, 'origin latitude [deg]', -90.0, 90.0)
    lon_deg: Optional[float] = param(None, 'origin longitude [deg]', -180.0, 180.0)
    alt_m: float = param(0.0, 'origin ellipsoidal height [m]', -1e4, 1e5)

    def __post_init__(self) -> None:
        check_fields(self)
        if (self.lat_deg is None) != (self.lon_deg is None):
            raise ConfigError('origin: give both lat_deg and lon_deg, or neither')

    def geodetic(self) -> Optional[GeodeticOrigin]:
        """Return the origin as a GeodeticOrigin, or None (the centre of the map)."""
        if self.lat_deg is None:
            return None
        return GeodeticOrigin(self.lat_deg, self.lon_deg, self.alt_m)


@dataclass(frozen=True)
class UavConfig:
    """
    The vehicle and the airspace it may use.

    Every airborne point of a plan is within [min_altitude_m, max_altitude_m] and keeps
    clearance_m from every obstacle, horizontally and vertically (:mod:`core.safety`).
    """

    altitude_m: Optional[float] = param(
        None, 'service altitude in the map frame [m], within [min_altitude_m, '
        'max_altitude_m]; null: chosen by altitude_rule', 0.0, 5000.0, True)
    altitude_rule: str = param(
        'ceiling', 'altitude when altitude_m is null: "ceiling" (max_altitude_m, among the '
        'buildings) or "above_roofs" (tallest obstacle + altitude_margin_m, the paper\'s rule; '
        'an error if above the ceiling)', choices=ALTITUDE_RULES)
    altitude_margin_m: float = param(10.0, 'margin over the tallest obstacle of the '
                                     '"above_roofs" rule [m]', 0.0, 1000.0)
    max_altitude_m: float = param(120.0, 'ceiling: highest flight altitude in the map frame '
                                  '[m] (120 m in the EU, 400 ft in the US)', 0.0, 5000.0, True)
    min_altitude_m: float = param(10.0, 'floor: lowest flight altitude in the map frame [m] '
                                  '(take-off and landing at the station excepted)', 0.0, 5000.0)
    clearance_m: float = param(5.0, 'least distance from every obstacle, horizontally and '
                               'vertically [m]', 0.0, 1000.0)
    service_levels: int = param(2, 'altitudes the UAV may serve from when altitude_m is null '
                                'and altitude_rule is ceiling: the ceiling and, evenly spaced '
                                'below it, down to just above every roof under the ceiling '
                                '[-]', 1, 10)
    transit_levels: int = param(3, 'flight levels for transit, from the lowest service '
                                'altitude up to the ceiling, evenly spaced, when a building '
                                'comes within the clearance of that altitude [-]', 1, 20)
    speed_mps: float = param(5.0, 'constant flight speed [m/s]', 0.0, 100.0, True)
    climb_mps: Optional[float] = param(None, 'vertical speed of climbs and descents [m/s]; '
                                       "null: the autopilot's climb speed, or speed_mps "
                                       "with autopilot 'none'", 0.0, 100.0, True)
    autopilot: str = param('none', "time model of the plan: 'none' (the paper's constant "
                           "speed) or the autopilot that flies it, 'ardupilot' or 'px4' "
                           '(its accelerations, corners, climb, descent and landing; see '
                           'core/flight_time.py)', choices=AUTOPILOTS)
    t_max_s: float = param(2100.0, 'flight time of a full battery, E_max / P_UAV [s]', 0.0, None,
                           True)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.min_altitude_m >= self.max_altitude_m:
            raise ConfigError(f'uav: min_altitude_m ({self.min_altitude_m:g} m) must be below '
                              f'max_altitude_m ({self.max_altitude_m:g} m)')
        if self.altitude_m is not None and not (
                self.min_altitude_m <= self.altitude_m <= self.max_altitude_m):
            where = 'above the ceiling' if self.altitude_m > self.max_altitude_m else \
                'below the floor'
            raise ConfigError(f'uav.altitude_m {self.altitude_m:g} m is {where}: the flight '
                              f'altitude must be within uav.min_altitude_m '
                              f'{self.min_altitude_m:g} m .. uav.max_altitude_m '
                              f'{self.max_altitude_m:g} m (raise the ceiling explicitly where '
                              'the law allows it)')

    @property
    def vertical_mps(self) -> float:
        """Return the optimizer's climb and descent speed [m/s] (see ``climb_mps``)."""
        return self.dynamics().climb_mps

    def dynamics(self) -> FlightDynamics:
        """Return how the autopilot flies (:class:`.flight_time.FlightDynamics`)."""
        return FlightDynamics.of(self.autopilot, self.speed_mps, self.climb_mps)


@dataclass(frozen=True)
class StationConfig:
    """Charging station: lat/lon or x/y (not both); z null: the roof under it, else the ground."""

    lat_deg: Optional[float] = param(None, 'station latitude [deg]', -90.0, 90.0)
    lon_deg: Optional[float] = param(None, 'station longitude [deg]', -180.0, 180.0)
    x_m: Optional[float] = param(None, 'station east coordinate in the map frame [m]')
    y_m: Optional[float] = param(None, 'station north coordinate in the map frame [m]')
    z_m: Optional[float] = param(None, 'station height [m]; null: roof under it, else 0', 0.0,
                                 5000.0)

    def __post_init__(self) -> None:
        check_fields(self)
        geo = (self.lat_deg is not None, self.lon_deg is not None)
        loc = (self.x_m is not None, self.y_m is not None)
        if geo[0] != geo[1] or loc[0] != loc[1]:
            raise ConfigError('station: give lat_deg with lon_deg, and x_m with y_m')
        if geo[0] and loc[0]:
            raise ConfigError('station: give lat/lon or x/y, not both')


@dataclass(frozen=True)
class ServiceAreaConfig:
    """Algorithm 3's grid."""

    grid_spacing_m: float = param(5.0, 'service-area grid spacing at the flight altitude [m]',
                                  0.1, 1000.0)
    margin_m: Optional[float] = param(
        None, 'service points stay this far inside the exact service region, so that a '
        'vehicle that reaches a waypoint within its acceptance radius (2 m) still serves '
        "[m]; null: 3 m with a uav.autopilot, 0 with 'none' (the paper's points)", 0.0, 1000.0)

    def __post_init__(self) -> None:
        check_fields(self)

    def point_margin_m(self, autopilot: str) -> float:
        """Return the margin of service points [m] for ``autopilot`` (see ``margin_m``)."""
        if self.margin_m is not None:
            return self.margin_m
        return 0.0 if autopilot == 'none' else AUTOPILOT_SERVICE_MARGIN_M


@dataclass(frozen=True)
class LinkConfig:
    """
    Parameters of the UAV-user THz link.

    Defaults: the paper's Section V, and a 1 MHz alert channel.

    The paper gives the carrier, the array gains and the transmit power but not the noise;
    bandwidth and noise figure are ours, chosen so that at the paper's 260 m altitude every
    priority has a non-empty service disk.
    """

    carrier_frequency_hz: float = param(140e9, 'carrier frequency [Hz]', 0.0, None, True)
    tx_power_w: float = param(0.01, 'transmit power [W]', 0.0, None, True)
    uav_antenna_gain_dbi: float = param(15.03, 'UAV 10x10 array gain [dBi]', -50.0, 80.0)
    user_antenna_gain_dbi: float = param(7.03, 'user 5x5 array gain [dBi]', -50.0, 80.0)
    bandwidth_hz: float = param(1e6, 'receiver noise bandwidth [Hz]', 0.0, None, True)
    noise_figure_db: float = param(10.0, 'receiver noise figure [dB]', 0.0, 50.0)
    noise_temperature_k: float = param(290.0, 'receiver noise temperature [K]', 0.0, None, True)
    absorption_db_per_km: float = param(
        0.9, 'molecular absorption at the carrier [dB/km] (ITU-R P.676 water vapour at '
        '140 GHz and 7.5 g/m3)', 0.0, 1000.0)
    ber_lowest_priority: float = param(1e-3, 'required BER as w -> 0', 0.0, 0.5, True)
    ber_highest_priority: float = param(1e-6, 'required BER at w = 1', 0.0, 0.5, True)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.ber_highest_priority > self.ber_lowest_priority:
            raise InvalidInputError(
                'ber_highest_priority must be <= ber_lowest_priority (higher priority, lower BER)')

    def noise_power_w(self) -> float:
        """Return the receiver noise power k T B F [W]."""
        return (BOLTZMANN_J_PER_K * self.noise_temperature_k * self.bandwidth_hz
                * 10.0 ** (self.noise_figure_db / 10.0))


@dataclass(frozen=True)
class GAConfig:
    """Algorithm 4's parameters."""

    population: int = param(100, 'population size P [-]', 2, 100_000)
    generations: int = param(300, 'number of generations G [-]', 1, 10_000_000)
    crossover_rate: float = param(0.9, 'crossover probability p_c [-]', 0.0, 1.0)
    mutation_rate: float = param(
        0.1, 'mutation probability p_m, per chromosome for the order and per point gene [-]',
        0.0, 1.0)
    elite: int = param(2, 'best individuals copied unchanged to the next generation [-]', 0,
                       100_000)
    tournament: int = param(3, 'tournament size of the parent selection [-]', 1, 100_000)
    lambda_: float = param(
        0.1, 'fitness factor lambda of the energy slack T_max - t_end (it also rewards short '
        'tours: keep it small next to the sum of w^I_w) [-]', 0.0, 1e12)
    mu: float = param(1e4, 'fitness reward mu per service point inside its area [s]', 0.0,
                      1e15)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.elite >= self.population:
            raise ConfigError(f'elite must be < population ({self.population}), '
                              f'got {self.elite}')
        if self.tournament > self.population:
            raise ConfigError(f'tournament must be <= population ({self.population}), '
                              f'got {self.tournament}')


@dataclass(frozen=True)
class PlannerConfig:
    """The optimizer."""

    method: str = param('default', 'optimization method', choices=METHODS)
    iw: float = param(2.0, 'priority exponent I_w of the objective sum(w^I_w t) [-]', 0.0, 50.0)
    iterations: int = param(200, 'Algorithm 5/6 iterations I [-]', 1, 10_000_000)
    order_solver: str = param(
        'dp', "Algorithm 5/6 ordering of the chosen points: exact DP, or the paper's MILP "
        '(flow or big-M form, scipy HiGHS)', choices=ORDER_SOLVERS)
    time_limit_s: float = param(60.0, 'bound on the optimization [s]', 0.0, 86400.0, True)
    seed: int = param(0, 'random seed [-]', 0, 2**63 - 1)
    en_route: bool = param(
        True, "method 'default': after the search, serve users on the way where that lowers "
        'the objective (false: every user at a stop)')
    en_route_spacing_m: float = param(
        2.0, 'sampling step along the path when looking for en-route service [m]', 0.01, 100.0)
    exact_candidates: int = param(
        3, "service points per user among which method 'exact' finds the optimum [-]", 1, 64)
    fleet_runs: int = param(
        1, 'a fleet (uavs): independent runs of the fleet optimizer with seeds seed, seed + 1, '
        '...; the best is kept; with planner.workers on Ray they run in parallel, in-process '
        'one after another, each with the whole time limit [-]', 1, 1000)
    workers: str = param(
        '0', "where the coarse parallel work runs (the users' service areas in batches): 0 "
        "in-process, 'local' / 'local:N' a private Ray on this machine (loopback only), "
        "'auto' the Ray cluster this machine has joined, 'ray://host:port' a Ray Client [-]")
    ga: GAConfig = field(default_factory=GAConfig)

    def __post_init__(self) -> None:
        if isinstance(self.workers, int) and not isinstance(self.workers, bool):
            object.__setattr__(self, 'workers', str(self.workers))   # YAML's 0
        check_fields(self)
        parse_workers(self.workers, 'workers')


@dataclass(frozen=True)
class VehicleConfig:
    """
    One vehicle of the fleet: its name, its own ``uav`` settings and station, its link.

    Attributes
    ----------
    name : str
        Unique name (the plan's and the bridge's key of this vehicle).
    uav : UavConfig
        Its speed, T_max, airspace (ceiling, floor, clearance), altitudes and autopilot.
    station : StationConfig
        Its charging station.
    mavlink_url : str or None
        Where its autopilot listens (e.g. ``udpin:127.0.0.1:14540``); None: given at upload.
    sysid : int
        Its MAVLink system id (1-255).

    """

    name: str
    uav: UavConfig
    station: StationConfig
    mavlink_url: Optional[str] = None
    sysid: int = 1


#: Keys of a ``uavs`` entry besides the ``uav`` fields it may set.
_VEHICLE_KEYS = ('name', 'station', 'mavlink_url', 'sysid')


@dataclass(frozen=True)
class Config:
    """
    Every parameter of the problem.

    ``uavs`` is the fleet: a list of vehicles, each a mapping with a unique ``name``, any
    field of ``uav`` (the top-level ``uav`` values are the defaults of each), a ``station``
    mapping (default: the top-level ``station``), a ``mavlink_url`` and a ``sysid``. Empty
    (the default): one vehicle, ``uav`` from ``station`` (:meth:`vehicles`).
    """

    origin: OriginConfig = field(default_factory=OriginConfig)
    buildings: BuildingsConfig = field(default_factory=BuildingsConfig)
    uav: UavConfig = field(default_factory=UavConfig)
    station: StationConfig = field(default_factory=StationConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    service_area: ServiceAreaConfig = field(default_factory=ServiceAreaConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    uavs: tuple = field(default=(), metadata={
        'doc': 'the fleet: a list of vehicles, each {name, station: {...}, mavlink_url, sysid,'
               ' and any uav key}; empty: one vehicle, uav and station'})

    def __post_init__(self) -> None:
        if not isinstance(self.uavs, (list, tuple)):
            raise ConfigError(f'uavs must be a list of vehicles, got {type(self.uavs).__name__}')
        fleet = tuple(v if isinstance(v, VehicleConfig) else self._vehicle(i, v)
                      for i, v in enumerate(self.uavs))
        names = [v.name for v in fleet]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise ConfigError(f'uavs[{i}].name {name!r} is used twice')
        object.__setattr__(self, 'uavs', fleet)

    def _vehicle(self, i: int, entry) -> VehicleConfig:
        """Return the VehicleConfig of ``uavs[i]``, its ``uav`` keys over the top-level ones."""
        where = f'uavs[{i}]'
        if not isinstance(entry, dict):
            raise ConfigError(f'{where} must be a mapping, got {type(entry).__name__}')
        uav_keys = {f.name for f in dataclasses.fields(UavConfig)}
        unknown = sorted(set(entry) - uav_keys - set(_VEHICLE_KEYS))
        if unknown:
            raise ConfigError(f"unknown config key '{where}.{unknown[0]}' (known: "
                              f'{", ".join(sorted(uav_keys | set(_VEHICLE_KEYS)))})')
        name = entry.get('name')
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(f'{where}.name must be a non-empty string, got {name!r}')
        uav = dataclasses.asdict(self.uav)
        uav.update({k: v for k, v in entry.items() if k in uav_keys})
        vehicle_uav = from_mapping(UavConfig, uav, f'{where}.')
        station = (self.station if entry.get('station') is None
                   else from_mapping(StationConfig, entry['station'], f'{where}.'))
        url = entry.get('mavlink_url')
        if url is not None and (not isinstance(url, str) or not url.strip()):
            raise ConfigError(f'{where}.mavlink_url must be a non-empty string, got {url!r}')
        sysid = entry.get('sysid', i + 1)
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise ConfigError(f'{where}.sysid must be an integer in 1..255, got {sysid!r}')
        return VehicleConfig(name.strip(), vehicle_uav, station, url, sysid)

    def vehicles(self) -> tuple:
        """Return the fleet: ``uavs``, or the one vehicle of ``uav`` and ``station``."""
        return self.uavs or (VehicleConfig('uav1', self.uav, self.station),)

    def for_vehicle(self, vehicle: VehicleConfig) -> 'Config':
        """Return this config with ``uav`` and ``station`` those of ``vehicle``, no fleet."""
        return dataclasses.replace(self, uav=vehicle.uav, station=vehicle.station, uavs=())


def load_config(path=None, overrides: Optional[dict] = None) -> Config:
    """
    Read a YAML config (or the defaults) and apply dotted overrides.

    Parameters
    ----------
    path
        YAML file, or None for the defaults.
    overrides
        {dotted.key: value}, e.g. {'planner.iw': 4.0}; None values are ignored.

    Raises
    ------
    ConfigError
        If the file cannot be read or parsed, or a key or value is invalid.

    """
    data: dict = {}
    if path is not None:
        try:
            with open(path, encoding='utf-8') as src:
                data = yaml.safe_load(src) or {}
        except OSError as err:
            raise ConfigError(f'config {path}: cannot read: {err.strerror}') from err
        except yaml.YAMLError as err:
            raise ConfigError(f'config {path}: not valid YAML: {err}') from err
        if not isinstance(data, dict):
            raise ConfigError(f'config {path}: top level must be a mapping')
    for key, value in unflatten({k: v for k, v in (overrides or {}).items()
                                 if v is not None}).items():
        section = data.setdefault(key, {}) if isinstance(value, dict) else None
        if section is None:
            data[key] = value
        elif isinstance(section, dict):
            _merge(section, value)
        else:
            raise ConfigError(f'config key {key!r} must be a mapping')
    try:
        return from_mapping(Config, data)
    except ConfigError as err:
        where = f'config {path}: ' if path is not None else 'config: '
        raise ConfigError(where + str(err)) from err


def _merge(dst: dict, src: dict) -> None:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = v


def default_config_yaml() -> str:
    """Return the defaults as a commented YAML document (config/default.yaml is this text)."""
    lines = ['# uav-priority-planner configuration: every parameter of the problem, with its',
             '# default. null means "derived" (see the comment). Units are SI; positions are',
             '# in the map frame (ENU, metres) unless named lat/lon.']
    opened: list = []
    for key, (value, f) in flatten(Config()).items():
        *path, name = key.split('.')
        depth = 0
        while depth < min(len(path), len(opened)) and path[depth] == opened[depth]:
            depth += 1
        for level in range(depth, len(path)):
            lines.append(f'{"  " * level}{path[level]}:')
        opened = path
        if isinstance(value, tuple):
            value = list(value)
        text = 'null' if value is None else yaml.safe_dump(value).splitlines()[0]
        lines.append(f'{"  " * len(path)}{name}: {text}  # {f.metadata.get("doc", "")}')
    return '\n'.join(lines) + '\n'
