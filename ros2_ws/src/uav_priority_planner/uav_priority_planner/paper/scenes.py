"""
The inputs and runs of the paper's experiments, shared by the figures and the reproduction.

Maps (the embedded Helsinki extract, ``synthetic``: :func:`core.synthetic.synthetic_downtown`,
or any map file), seeded instances (users, their service areas, the station on the roof
nearest the map centre, the altitude), one optimizer run through
:func:`core.optimize.solve.solve` and its plan (:func:`core.planning.build_plan`), the
trade-off and convergence runs, and what is measured on a plan's en-route services
(:func:`stops_path_m`, :func:`stops_only_time_s`, :func:`en_route_offsets`).
"""

import dataclasses
from dataclasses import dataclass
import math
import os
import pathlib
import sys
from typing import Callable, Dict, List, Optional, Sequence, Union

import numpy as np
from tqdm import tqdm

from ..core.config import Config, load_config
from ..core.errors import InvalidInputError
from ..core.frames import GeodeticOrigin
from ..core.geometry.los import LosIndex
from ..core.maps import default_map_path, load_map
from ..core.obstacles import ObstacleMap
from ..core.optimize.anytime import Progress
from ..core.optimize.problem import Problem, Vehicle
from ..core.optimize.solve import solve
from ..core.optimize.tour import SolveResult
from ..core.plan import Plan
from ..core.planning import build_plan, vehicle_of
from ..core.scenario import random_users, roof_station_xy
from ..core.service_area import service_area_grid
from ..core.synthetic import synthetic_downtown
from ..core.users import GroundUser

#: The --map value that selects :func:`core.synthetic.synthetic_downtown`.
SYNTHETIC = 'synthetic'
#: The methods compared in the convergence figure: Algorithms 4, 5, 6 and the default.
CONVERGENCE_METHODS = ('ga', 'alg5', 'alg6', 'default')
#: Legend labels of the methods.
METHOD_LABELS = {'ga': 'Alg. 4 (GA)', 'alg5': 'Alg. 5', 'alg6': 'Alg. 6',
                 'default': 'default (ours)', 'exact': 'exact'}
#: The priority exponents of the trade-off figure (the paper's Fig. cf).
TRADEOFF_IWS = (0.0, 2.0, 4.0)
#: Iterations (Alg. 5/6) or generations (GA) when only the time limit should stop a run.
UNBOUNDED_ITERATIONS = 10_000_000


#: The paper's airspace: 10 m above the tallest obstacle (260 m over the synthetic downtown),
#: under a ceiling the paper does not have. Every experiment of this package (figures, the
#: reproduction report, the paper-faithful benches) sets it explicitly, above any building
#: (core.obstacles.MAX_OBSTACLE_HEIGHT_M): the law's 120 m (the default) is not the paper's.
PAPER_AIRSPACE = {'uav.altitude_rule': 'above_roofs', 'uav.max_altitude_m': 1000.0}


def paper_config(path=None, overrides: Optional[dict] = None) -> Config:
    """
    Return the config of the paper's experiments: the file's, in :data:`PAPER_AIRSPACE`.

    ``overrides`` (dotted keys, e.g. ``uav.altitude_m``) apply last; the airspace keys of
    the file are replaced by the paper's.
    """
    return load_config(path, {**PAPER_AIRSPACE, **(overrides or {})})


def quartiles(values) -> tuple:
    """
    Return the (median, 25th, 75th percentile) over axis 0, inf counting as the largest.

    Entries whose percentile falls on an inf are inf (e.g. before a method's first tour).
    """
    v = np.asarray(values, dtype=float)
    big = np.finfo(float).max
    out = [np.percentile(np.where(np.isfinite(v), v, big), q, axis=0) for q in (50, 25, 75)]
    return tuple(np.where(o > 1e300, np.inf, o) for o in out)


def progress_enabled() -> bool:
    """Return True when progress bars should show: stdout and stderr are terminals, no CI."""
    if os.environ.get('CI'):
        return False
    return sys.stdout.isatty() and sys.stderr.isatty()


def progress_bar(total: int, desc: str) -> tqdm:
    """Return a tqdm bar on stderr, disabled unless :func:`progress_enabled`."""
    return tqdm(total=total, desc=desc, disable=not progress_enabled(), leave=False,
                file=sys.stderr, dynamic_ncols=True)


# ----------------------------------------------------------------------------------------
# Inputs: map, config, users, instances.


def load_figure_map(map_arg: Optional[str], config: Config,
                    origin: Optional[GeodeticOrigin] = None) -> ObstacleMap:
    """
    Return the map of ``map_arg``: None for Helsinki, ``'synthetic'`` or a map file.

    ``origin`` (else the config's) fixes the local frame of a map file; the synthetic
    downtown has its own (West Bay, Doha).
    """
    if map_arg == SYNTHETIC:
        if origin is not None:
            raise InvalidInputError('--origin does not apply to the synthetic downtown '
                                    '(its frame is fixed)')
        return synthetic_downtown()
    if origin is None:
        origin = config.origin.geodetic()
    return load_map(map_arg or default_map_path(), config.buildings, origin)


def map_label(obstacle_map: ObstacleMap) -> str:
    """Return a short name of the map for titles (file name, or the synthetic's name)."""
    source = str(obstacle_map.source)
    if source.startswith('synthetic_downtown'):
        return 'synthetic downtown'
    return pathlib.Path(source).name or source


def with_roof_station(config: Config, obstacle_map: ObstacleMap) -> Config:
    """Return ``config`` with the station on the roof nearest the map centre, unless set."""
    st = config.station
    if st.lat_deg is not None or st.x_m is not None:
        return config
    sx, sy = roof_station_xy(obstacle_map)
    return dataclasses.replace(config, station=dataclasses.replace(st, x_m=sx, y_m=sy))


@dataclass(frozen=True)
class Instance:
    """
    One planning instance: map, users and their service areas, station, altitude, config.

    ``areas`` holds every user's area (empty ones included); ``servable`` the non-empty ones,
    which the optimizers plan over.
    """

    obstacle_map: ObstacleMap
    los: LosIndex
    users: tuple
    areas: tuple
    vehicle: Vehicle
    config: Config
    seed: int

    @property
    def servable(self) -> list:
        """Return the users' non-empty service areas."""
        return [a for a in self.areas if not a.empty]

    @property
    def altitude_m(self) -> float:
        """Return the flight altitude [m]."""
        return self.vehicle.altitude_m

    def problem(self, iw: float) -> Problem:
        """Return the optimization problem over the servable users with exponent ``iw``."""
        return Problem(self.servable, self.vehicle, iw, self.los)


def make_instance(obstacle_map: ObstacleMap, config: Config, n_users: int, seed: int,
                  los: Optional[LosIndex] = None,
                  users: Optional[Sequence[GroundUser]] = None) -> Instance:
    """
    Return a seeded instance: ``n_users`` random users (or ``users``) and their areas.

    The station and altitude come from the config (:func:`with_roof_station` first), the
    service areas from Algorithm 3's grid over the exact regions (config grid spacing).
    """
    config = with_roof_station(config, obstacle_map)
    los = los if los is not None else LosIndex(obstacle_map.prisms)
    users = tuple(users) if users is not None else tuple(
        random_users(obstacle_map, n_users, seed))
    vehicle = vehicle_of(config, obstacle_map)
    spacing = config.service_area.grid_spacing_m
    areas = tuple(service_area_grid(u, config.link, vehicle.altitude_m, spacing, los)
                  for u in users)
    return Instance(obstacle_map, los, users, areas, vehicle, config, seed)


# ----------------------------------------------------------------------------------------
# One optimizer run on an instance, and its plan.


def run_config(inst: Instance, method: str, iw: float, seed: int, time_limit_s: float,
               iterations: Optional[int] = None) -> Config:
    """
    Return the instance's config with the planner of one run: method, I_w, seed and bounds.

    ``iterations`` sets the Alg. 5/6 iterations, the default's restarts and the GA's
    generations (None: the config's; ``UNBOUNDED_ITERATIONS``: only the time limit stops).
    """
    settings = dataclasses.replace(inst.config.planner, method=method, iw=float(iw),
                                   seed=int(seed), time_limit_s=float(time_limit_s))
    if iterations is not None:
        settings = dataclasses.replace(settings, iterations=int(iterations),
                                       ga=dataclasses.replace(settings.ga,
                                                              generations=int(iterations)))
    return dataclasses.replace(inst.config, planner=settings)


def run_solver(inst: Instance, config: Config,
               on_progress: Optional[Callable] = None) -> SolveResult:
    """Run the planner of ``config`` (:func:`run_config`) on the instance (``solve``)."""
    return solve(inst.problem(config.planner.iw), config.planner, on_progress)


def run_plan(inst: Instance, config: Config, result: SolveResult) -> Plan:
    """
    Return the plan of a :func:`run_solver` result on the instance (its tour is set).

    The plan (:func:`core.planning.build_plan`) carries the run's method, seed and I_w from
    ``config``; every user of the instance is in it, those without a service area unserved.
    """
    return build_plan(inst.obstacle_map, inst.areas, inst.problem(config.planner.iw), result,
                      config)


# ----------------------------------------------------------------------------------------
# The path through the stops of a plan, and how its en-route services lie on it.


def stops_path_m(plan: Plan) -> np.ndarray:
    """
    Return the path through the stops alone (k, 3) [m].

    Station, up to the flight altitude, the service points of the users served at a stop
    in order of service, back above the station, down: the flight without the en-route
    service points.
    """
    st = np.asarray(plan.station_m, dtype=float)
    above = np.array([st[0], st[1], plan.altitude_m])
    stops = sorted((u.t_s, u.service_xyz_m) for u in plan.users if u.served and not u.en_route)
    return np.vstack([st, above, *[np.asarray(p) for _, p in stops], above, st])


def stops_only_time_s(plan: Plan) -> float:
    """
    Return the flight time [s] of :func:`stops_path_m` at the plan's speed.

    The plan's ``mission_time_s`` minus this is the time that serving users en route adds.
    """
    path = stops_path_m(plan)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) / plan.speed_mps


def en_route_offsets(plan: Plan) -> tuple:
    """
    Return (largest distance [m], largest time error [s]) of the en-route services.

    The distance is that of each en-route service point from :func:`stops_path_m`; the
    time error compares its service time with the time the UAV passes its nearest point on
    that path at the plan's speed. Both are 0 for a plan without en-route users.
    """
    path = stops_path_m(plan)
    a, b = path[:-1], path[1:]
    seg = b - a
    length = np.linalg.norm(seg, axis=1)
    arc0 = np.concatenate([[0.0], np.cumsum(length)])[:-1]
    dist_max = time_max = 0.0
    for u in plan.users:
        if not (u.served and u.en_route):
            continue
        p = np.asarray(u.service_xyz_m, dtype=float)
        f = np.clip(np.einsum('ij,ij->i', p - a, seg) / np.maximum(length ** 2, 1e-300),
                    0.0, 1.0)
        d = np.linalg.norm(a + f[:, None] * seg - p, axis=1)
        # Where the path passes the point more than once, the pass nearest in time.
        near = d <= d.min() + 1e-6
        passed_s = (arc0 + f * length) / plan.speed_mps
        dist_max = max(dist_max, float(d.min()))
        time_max = max(time_max, float(np.abs(passed_s[near] - float(u.t_s)).min()))
    return dist_max, time_max


# ----------------------------------------------------------------------------------------
# The trade-off runs (Fig. cf).


@dataclass(frozen=True)
class TradeoffData:
    """
    Trajectory times of the trade-off runs.

    ``mission_s[method]`` and ``objective[method]`` are (seeds, iws) arrays [s],
    ``en_route[method]`` the users served en route, ``feasible[method]`` whether T_max held,
    ``limited[method]`` whether a run stopped at its time limit; ``plans`` the first seed's
    plans of the first method, one per I_w; ``iterations[method]`` the iterations (restarts
    for ``default``) of every run.
    """

    map_name: str
    n_users: int
    seeds: tuple
    iws: tuple
    methods: tuple
    iterations: Dict[str, int]
    altitude_m: float
    mission_s: Dict[str, np.ndarray]
    objective: Dict[str, np.ndarray]
    en_route: Dict[str, np.ndarray]
    feasible: Dict[str, np.ndarray]
    limited: Dict[str, np.ndarray]
    plans: tuple

    def median_s(self, method: str) -> np.ndarray:
        """Return the median trajectory time over seeds for each I_w [s]."""
        return np.median(self.mission_s[method], axis=0)


def tradeoff_data(obstacle_map: ObstacleMap, config: Config, n_users: int = 12,
                  seeds: Sequence[int] = range(5), methods: Sequence[str] = ('alg6',),
                  iterations: Union[int, Dict[str, int]] = 200, time_limit_s: float = 60.0,
                  iws: Sequence[float] = TRADEOFF_IWS) -> TradeoffData:
    """
    Run every method for every seed and I_w; return the trajectory times.

    Each seed gives one instance (``n_users`` random users, :func:`make_instance`); every
    method runs ``iterations`` iterations (restarts for ``default``; one number, or one per
    method) with that seed, bounded by ``time_limit_s`` each.
    """
    seeds, iws, methods = tuple(int(s) for s in seeds), tuple(iws), tuple(methods)
    if not isinstance(iterations, dict):
        iterations = {m: int(iterations) for m in methods}
    shape = (len(seeds), len(iws))
    out = {k: {m: np.zeros(shape, dtype=dt) for m in methods}
           for k, dt in (('mission', float), ('objective', float), ('en_route', int),
                         ('feasible', bool), ('limited', bool))}
    plans = []
    los = LosIndex(obstacle_map.prisms)
    altitude = math.nan
    with progress_bar(len(seeds) * len(iws) * len(methods), 'tradeoff') as bar:
        for i, seed in enumerate(seeds):
            inst = make_instance(obstacle_map, config, n_users, seed, los)
            altitude = inst.altitude_m
            for j, iw in enumerate(iws):
                for m in methods:
                    config_run = run_config(inst, m, iw, seed, time_limit_s, iterations[m])
                    res = run_solver(inst, config_run)
                    if res.tour is None:
                        raise InvalidInputError(f'tradeoff: {m} found no tour for seed {seed}, '
                                                f'I_w = {iw:g}: {res.message}')
                    out['mission'][m][i, j] = res.tour.mission_time_s
                    out['objective'][m][i, j] = res.tour.objective
                    out['en_route'][m][i, j] = sum(v[2] for v in res.tour.service.values())
                    out['feasible'][m][i, j] = res.feasible
                    out['limited'][m][i, j] = res.status == 'time_limit'
                    if i == 0 and m == methods[0]:
                        plans.append(run_plan(inst, config_run, res))
                    bar.update(1)
    return TradeoffData(map_label(obstacle_map), n_users, seeds, iws, methods, iterations,
                        altitude, out['mission'], out['objective'], out['en_route'],
                        out['feasible'], out['limited'], tuple(plans))


# ----------------------------------------------------------------------------------------
# The convergence runs (Fig. sg1).


@dataclass(frozen=True)
class ConvergenceData:
    """
    Best objective versus processing time of each method on each instance.

    ``traces[method][i]`` is the (k, 2) array of (elapsed [s], best objective [s]) at every
    improvement; ``final_objective``, ``mission_s``, ``time_to_best_s`` and ``first_s`` (the
    first tour) are (instances,) arrays, NaN where a method found no tour; ``iterations`` the
    iterations (generations, restarts) each run made and ``elapsed_s`` how long it ran.
    """

    map_name: str
    n_users: int
    iw: float
    seeds: tuple
    methods: tuple
    budget_s: float
    traces: Dict[str, List[np.ndarray]]
    final_objective: Dict[str, np.ndarray]
    mission_s: Dict[str, np.ndarray]
    time_to_best_s: Dict[str, np.ndarray]
    first_s: Dict[str, np.ndarray]
    iterations: Dict[str, np.ndarray]
    elapsed_s: Dict[str, np.ndarray]

    def best_known(self) -> np.ndarray:
        """Return each instance's best objective over all methods [s]."""
        return self.best_of(self.methods)

    def ratio_at(self, method: str, times_s: np.ndarray) -> np.ndarray:
        """Return (instances, times) best objective so far / best known (inf before a tour)."""
        ref = self.best_known()
        out = np.full((len(self.seeds), len(times_s)), np.inf)
        for i, tr in enumerate(self.traces[method]):
            if len(tr) == 0:
                continue
            k = np.searchsorted(tr[:, 0], times_s, side='right') - 1
            ok = k >= 0
            out[i, ok] = tr[k[ok], 1] / ref[i]
        return out

    def best_of(self, methods: Sequence[str]) -> np.ndarray:
        """Return each instance's best objective over ``methods`` [s]."""
        return np.nanmin(np.vstack([self.final_objective[m] for m in methods]), axis=0)

    def time_to_within(self, method: str, rel_tol: float,
                       reference: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return per instance the time [s] to reach (1 + rel_tol) x the reference (inf: never).

        The reference defaults to :meth:`best_known`.
        """
        ref = self.best_known() if reference is None else np.asarray(reference, dtype=float)
        out = np.full(len(self.seeds), np.inf)
        for i, tr in enumerate(self.traces[method]):
            hit = np.flatnonzero(tr[:, 1] <= ref[i] * (1.0 + rel_tol)) if len(tr) else []
            if len(hit):
                out[i] = tr[hit[0], 0]
        return out


def convergence_data(obstacle_map: ObstacleMap, config: Config, n_users: int = 10,
                     seeds: Sequence[int] = range(5),
                     methods: Sequence[str] = CONVERGENCE_METHODS, budget_s: float = 10.0,
                     iw: float = 2.0) -> ConvergenceData:
    """
    Run every method on every seeded instance for ``budget_s`` each; record the traces.

    Every run goes through :func:`core.optimize.solve.solve` with the instance's seed and
    unbounded iterations (only the budget stops it); ``on_progress`` records the best
    objective at every improvement.
    """
    seeds, methods = tuple(int(s) for s in seeds), tuple(methods)
    traces = {m: [] for m in methods}
    fields = {k: {m: np.full(len(seeds), np.nan) for m in methods}
              for k in ('objective', 'mission', 'best', 'first', 'iterations', 'elapsed')}
    los = LosIndex(obstacle_map.prisms)
    with progress_bar(len(seeds) * len(methods), 'convergence') as bar:
        for i, seed in enumerate(seeds):
            inst = make_instance(obstacle_map, config, n_users, seed, los)
            for m in methods:
                trace = []

                def on_progress(record: Progress, trace=trace) -> None:
                    best = record.best_objective_s
                    if math.isfinite(best) and (not trace or best < trace[-1][1]):
                        trace.append((record.elapsed_s, best))

                res = run_solver(inst, run_config(inst, m, iw, seed, budget_s,
                                                  UNBOUNDED_ITERATIONS), on_progress)
                traces[m].append(np.array(trace, dtype=float).reshape(-1, 2))
                fields['iterations'][m][i] = res.iterations
                fields['elapsed'][m][i] = res.elapsed_s
                if res.tour is not None:
                    fields['objective'][m][i] = res.tour.objective
                    fields['mission'][m][i] = res.tour.mission_time_s
                    fields['best'][m][i] = res.time_to_best_s
                    fields['first'][m][i] = trace[0][0] if trace else np.nan
                bar.update(1)
    return ConvergenceData(map_label(obstacle_map), n_users, iw, seeds, methods,
                           float(budget_s), traces, fields['objective'], fields['mission'],
                           fields['best'], fields['first'], fields['iterations'],
                           fields['elapsed'])
