"""
OR-Tools routing as a reference orderer: fixed points, minimize sum_i w_i t_i (benchmark only).

Run by bench_optimize.py in a subprocess whose path has OR-Tools first (it is installed apart,
by ``scripts/bench_deps.sh``, because it needs an older protobuf than the project's MAVSDK).
Reads one JSON object on stdin::

    {"dist_m": n+1 x n+1 (node 0 = the point above the station), "weights": n,
     "budget_m": float or null, "time_limit_s": float}

and prints {"order": [...users 0..n-1...], "status": str}. The weighted latency is modelled as
OR-Tools users do for cumulative-time costs: a time dimension (distance in cm as time) with a
soft upper bound 0 on each user's cumul, of cost coefficient proportional to its weight, so
that the objective is sum_i coef_i * cumul_i; the arc cost (the tour length) is kept as a
small tie-breaker. Guided local search runs until the time limit.
"""

import json
import sys

from ortools.constraint_solver import pywrapcp, routing_enums_pb2

#: Distances become integers in this unit (1 cm).
SCALE = 100.0
#: Largest integer weight coefficient (weights are scaled so that the largest gets this).
WEIGHT_SCALE = 1000


def guided_local_search(time_limit_s: float):
    """Return the search parameters: cheapest arc first, guided local search until the limit."""
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.time_limit.FromMilliseconds(int(1000 * time_limit_s))
    return params


def main() -> int:
    """Read the instance, solve it, print the order."""
    data = json.load(sys.stdin)
    dist = [[int(round(d * SCALE)) for d in row] for row in data['dist_m']]
    weights = data['weights']
    n = len(weights)
    top = max(weights)
    coef = [max(1, int(round(WEIGHT_SCALE * w / top))) for w in weights]
    manager = pywrapcp.RoutingIndexManager(n + 1, 1, 0)
    routing = pywrapcp.RoutingModel(manager)

    def transit(i, j):
        return dist[manager.IndexToNode(i)][manager.IndexToNode(j)]

    cb = routing.RegisterTransitCallback(transit)
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    budget = data.get('budget_m')
    cap = int(round(budget * SCALE)) if budget is not None else sum(map(max, dist)) + 1
    routing.AddDimension(cb, 0, cap, True, 'time')
    time_dim = routing.GetDimensionOrDie('time')
    for user in range(n):
        time_dim.SetCumulVarSoftUpperBound(manager.NodeToIndex(user + 1), 0, coef[user])
    solution = routing.SolveWithParameters(guided_local_search(data['time_limit_s']))
    if solution is None:
        print(json.dumps({'order': None, 'status': str(routing.status())}))
        return 0
    order = []
    index = solution.Value(routing.NextVar(routing.Start(0)))
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index) - 1)
        index = solution.Value(routing.NextVar(index))
    print(json.dumps({'order': order, 'status': str(routing.status())}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
