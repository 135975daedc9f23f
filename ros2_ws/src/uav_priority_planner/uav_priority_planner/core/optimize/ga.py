"""
The paper's Algorithm 4: a genetic algorithm over visiting orders and service points.

A chromosome is a permutation of the users (the visiting order) and one service-point gene
per user. As in the paper, a point gene ranges over every node of the user's grid S_u,i
(valid or not), and the fitness rewards valid nodes and the energy slack:

    F = -sum_i w_i^I_w t_i + lambda (T_max - t_end) + mu sum_i 1(r_i in S_i)
        - gamma 1(r_end != r_station)

(t_end is the time back on the station). Each generation: tournament selection, order
crossover (OX) of the permutations and uniform crossover of the point genes with probability
p_c, mutation with probability p_m (a swap or an inversion of the order; a random grid node
for a point gene), elitism. The fitness is evaluated for the whole population at once.

The result is the best feasible individual seen (every point valid and t_end <= T_max), by
the problem's objective sum_i w_i^I_w t_i; the fitness only steers the search. The UAV
climbs vertically from the station to the flight altitude, flies the stops in that plane and
descends back (:func:`tour.build_tour`, as for Algorithm 6), hovering at each stop for its
user's dwell time; times count from leaving the station.
"""

from dataclasses import dataclass
import math

import numpy as np

from .anytime import AnytimeBest, Clock, ProgressCallback, StopRequest
from .problem import Problem
from .tour import build_tour, SolveResult
from ..config import PlannerConfig


@dataclass(frozen=True)
class _Grid:
    """Every grid node of every area, flattened."""

    nodes_xyz_m: np.ndarray      # (total, 3): node coordinates, areas one after another
    node_valid: np.ndarray       # (total,) bool: s_u,i of each node
    offset: np.ndarray           # (n,) int: first node of each area
    size: np.ndarray             # (n,) int: node count of each area


def _grid(problem: Problem) -> _Grid:
    nodes, valid, sizes = [], [], []
    for a in problem.areas:
        xyz, ok = a.grid_nodes()
        nodes.append(xyz)
        valid.append(ok)
        sizes.append(len(ok))
    size = np.array(sizes, dtype=np.int64)
    offset = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
    return _Grid(np.vstack(nodes).reshape(-1, 3), np.concatenate(valid), offset, size)


def _fitness(order: np.ndarray, genes: np.ndarray, problem: Problem, grid: _Grid,
             lambda_: float, mu: float) -> tuple:
    """
    Return (fitness, objective, t_end, feasible) of a population, all (P,).

    ``order`` (P, n) holds user indices in flight order, ``genes`` (P, n) each user's node
    (index into its own grid, row-major), by user. Legs come from the problem's travel
    model, all of the population's at once.
    """
    npop, n = order.shape
    vehicle = problem.vehicle
    node = grid.offset[order] + np.take_along_axis(genes, order, axis=1)    # flight order
    above = np.broadcast_to(vehicle.above_m, (npop, 1, 3))
    path = np.concatenate([above, grid.nodes_xyz_m[node], above], axis=1)   # (P, n + 2, 3)
    legs = problem.travel.leg_m(path[:, :-1], path[:, 1:])                  # (P, n + 1)
    # Arrival at each stop (and back above the station): the hovering at the stops before
    # it included.
    hovered = np.cumsum(problem.dwell_s[order], axis=1)                      # (P, n)
    arrival = vehicle.climb_s + np.cumsum(legs, axis=1) / vehicle.speed_mps
    arrival[:, 1:] += hovered
    objective = (problem.weights[order] * arrival[:, :n]).sum(axis=1)
    t_end = arrival[:, n] + vehicle.climb_s
    n_valid = grid.node_valid[node].sum(axis=1)
    # gamma term: every tour of this model ends with the flight back and the descent onto
    # the station, so 1(r_end != r_station) is always 0 and gamma never contributes.
    fitness = -objective + lambda_ * (vehicle.t_max_s - t_end) + mu * n_valid
    feasible = (n_valid == n) & (t_end <= vehicle.t_max_s)
    return fitness, objective, t_end, feasible


def _tournament(rng, fitness: np.ndarray, count: int, size: int) -> np.ndarray:
    """Return ``count`` parent indices, each the fittest of ``size`` random individuals."""
    entrants = rng.integers(0, fitness.size, (count, size))
    return entrants[np.arange(count), np.argmax(fitness[entrants], axis=1)]


def _order_crossover(rng, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """
    Return OX children of parent rows p1, p2 (m, n), vectorized over the rows.

    The child keeps p1's genes on a random cut [a, b) and takes the others in p2's order,
    starting after the cut and wrapping around (Davis' order crossover).
    """
    m, n = p1.shape
    cuts = np.sort(rng.integers(0, n + 1, (m, 2)), axis=1)
    a, b = cuts[:, :1], cuts[:, 1:]
    cols = np.arange(n)[None, :]
    in_cut = (cols >= a) & (cols < b)
    child = np.where(in_cut, p1, -1)
    rows = np.arange(m)[:, None]
    kept = np.zeros((m, n), dtype=bool)                          # gene taken from p1?
    kept[np.broadcast_to(rows, (m, n))[in_cut], p1[in_cut]] = True
    rot = (b + cols) % n                                         # positions from b on
    donor = p2[rows, rot]                                        # p2's genes from b on
    use = ~kept[rows, donor]
    free = ~in_cut[rows, rot]
    # The k-th usable donor gene goes to the k-th free position (both counted from b).
    src = np.argsort(~use, axis=1, kind='stable')
    dst = np.argsort(~free, axis=1, kind='stable')
    count = use.sum(axis=1, keepdims=True)
    fill = cols < count
    child[np.broadcast_to(rows, (m, n))[fill], rot[rows, dst][fill]] = donor[rows, src][fill]
    return child


def _mutate_order(rng, order: np.ndarray, rate: float) -> None:
    """Swap two genes or invert a slice, each chromosome with probability ``rate``."""
    m, n = order.shape
    if n < 2:
        return
    hit = np.flatnonzero(rng.random(m) < rate)
    first = rng.integers(0, n, hit.size)
    second = (first + 1 + rng.integers(0, n - 1, hit.size)) % n          # != first
    pairs = np.sort(np.column_stack([first, second]), axis=1)
    inversion = rng.random(hit.size) < 0.5
    for r, (i, j), inv in zip(hit, pairs, inversion):
        if inv:
            order[r, i:j + 1] = order[r, i:j + 1][::-1].copy()
        else:
            order[r, [i, j]] = order[r, [j, i]]


def _random_genes(rng, grid: _Grid, shape) -> np.ndarray:
    """Return uniformly random nodes, (m, n): column k ranges over area k's whole grid."""
    return (rng.random(shape) * grid.size[None, :]).astype(np.int64)


def solve_ga(problem: Problem, settings: PlannerConfig, progress: ProgressCallback = None,
             stop: StopRequest = None) -> SolveResult:
    """
    Run Algorithm 4 over the users' service-area grids.

    Parameters
    ----------
    problem
        The problem (each area with a non-empty grid).
    settings
        Seed, time limit and ``ga`` (population, generations, rates, fitness factors).
    progress
        Called with an :class:`anytime.Progress` after every generation; its best objective
        is NaN until a feasible individual was seen.
    stop
        Polled once per generation; when it returns True the run ends with the best so far
        (status 'cancelled').

    Returns
    -------
    SolveResult
        The best feasible tour, or status 'no_solution'; ``iterations`` counts generations,
        ``details`` the fitness evaluations and the largest fitness F seen (feasible or
        not). The same seed gives the same result unless the time limit stops the run.

    """
    clock = Clock(settings.time_limit_s, stop)
    params = settings.ga
    n = problem.n
    for a in problem.areas:
        if len(a.grid_nodes()[1]) == 0:
            return SolveResult('no_solution', False, f'user {a.user.user_id} has no '
                               'service-area grid', None, False, 0, clock.elapsed_s(), 0.0,
                               'ga', {'evaluations': 0, 'best_fitness': -math.inf})
    grid = _grid(problem)
    rng = np.random.default_rng(settings.seed)
    npop = params.population
    order = np.argsort(rng.random((npop, n)), axis=1)
    genes = _random_genes(rng, grid, (npop, n))
    fit, obj, t_end, feas = _fitness(order, genes, problem, grid, params.lambda_, params.mu)
    evaluations = npop
    best = AnytimeBest(problem.vehicle.t_max_s, clock)      # item: (order, genes)
    best_fitness = float(fit.max())

    def keep_best(order_, genes_, obj_, t_end_, feas_):
        if feas_.any():
            cand = np.flatnonzero(feas_)
            k = cand[np.argmin(obj_[cand])]
            best.offer(float(obj_[k]), float(t_end_[k]), (order_[k].copy(), genes_[k].copy()))

    keep_best(order, genes, obj, t_end, feas)
    status = 'completed'
    done = 0
    n_child = npop - params.elite
    for gen in range(params.generations):
        if clock.elapsed_s() > settings.time_limit_s:
            status = 'time_limit'
            break
        if clock.stopped():
            status = 'cancelled'
            break
        # Selection, crossover, mutation.
        parents = _tournament(rng, fit, 2 * n_child, params.tournament).reshape(n_child, 2)
        o1, o2 = order[parents[:, 0]], order[parents[:, 1]]
        g1, g2 = genes[parents[:, 0]], genes[parents[:, 1]]
        cross = rng.random(n_child) < params.crossover_rate
        child_order = o1.copy()
        child_genes = g1.copy()
        if cross.any() and n > 1:
            child_order[cross] = _order_crossover(rng, o1[cross], o2[cross])
        take2 = cross[:, None] & (rng.random((n_child, n)) < 0.5)
        child_genes[take2] = g2[take2]
        _mutate_order(rng, child_order, params.mutation_rate)
        hit = rng.random((n_child, n)) < params.mutation_rate
        child_genes[hit] = _random_genes(rng, grid, (n_child, n))[hit]
        cfit, cobj, ct_end, cfeas = _fitness(child_order, child_genes, problem, grid,
                                             params.lambda_, params.mu)
        evaluations += n_child
        best_fitness = max(best_fitness, float(cfit.max()))
        keep_best(child_order, child_genes, cobj, ct_end, cfeas)
        # Next generation: the elite of the current population and the offspring.
        elite = np.argsort(-fit, kind='stable')[:params.elite]
        order = np.concatenate([order[elite], child_order])
        genes = np.concatenate([genes[elite], child_genes])
        fit = np.concatenate([fit[elite], cfit])
        done = gen + 1
        if progress is not None:
            progress(best.progress(done, params.generations, n))
    details = {'evaluations': evaluations, 'best_fitness': best_fitness}
    if not best.found:
        return SolveResult('no_solution', False,
                           f'no feasible individual in {done} generations (every point inside '
                           f'its service area and t_end <= t_max '
                           f'{problem.vehicle.t_max_s:.1f} s)', None, False,
                           done, clock.elapsed_s(), 0.0, 'ga', details)
    best_order, best_genes = best.item
    chosen = grid.nodes_xyz_m[grid.offset + best_genes]              # by user
    tour = build_tour(problem, chosen, best_order)
    message = (f'{done} generations, {evaluations} evaluations, best objective '
               f'{tour.objective:.1f} s')
    return SolveResult(status, True, message, tour, True, done, clock.elapsed_s(),
                       best.time_to_best_s, 'ga', details)
