"""
OR-Tools routing as the fleet's reference: K vehicles, fixed points, sum_i w_i t_i (bench only).

Run by bench_fleet.py in a subprocess whose path has OR-Tools first (installed apart by
``scripts/bench_deps.sh``). Reads one JSON object on stdin::

    {"times_s": K x (n+1) x (n+1) (node 0 = the point above vehicle k's station, travel
     times of vehicle k, hovering excluded), "climb_s": K, "budget_s": K (airborne bounds),
     "weights": n, "time_limit_s": float}

and prints {"routes": [[users of vehicle 0 in order], ...], "status": str}. Each vehicle has
its own depot node (n + 1 + k, a copy of its station) and its own transit times; the weighted
latency is modelled as for one vehicle (``ortools_order.py``): a time dimension per vehicle
(times in ms, each vehicle's cumul starting at its climb time), with a soft upper bound 0 on
each user's cumul of cost proportional to its weight, and the vehicle's budget as its span
bound. Guided local search runs until the time limit.
"""

import json
import sys

from ortools.constraint_solver import pywrapcp
from ortools_order import guided_local_search

#: Times become integers in this unit (1 ms).
SCALE = 1000.0
#: Largest integer weight coefficient (weights are scaled so that the largest gets this).
WEIGHT_SCALE = 1000


def main() -> int:
    """Read the instance, solve it, print the routes."""
    data = json.load(sys.stdin)
    times = data['times_s']
    weights = data['weights']
    n_veh = len(times)
    n = len(weights)
    top = max(weights)
    coef = [max(1, int(round(WEIGHT_SCALE * w / top))) for w in weights]
    # Nodes: 0..n-1 the users, n + k the depot of vehicle k.
    starts = [n + k for k in range(n_veh)]
    manager = pywrapcp.RoutingIndexManager(n + n_veh, n_veh, starts, starts)
    routing = pywrapcp.RoutingModel(manager)

    def matrix_index(node: int) -> int:
        # A depot node is its vehicle's row 0 (no vehicle passes another's depot).
        return 0 if node >= n else node + 1

    callbacks = []
    for k in range(n_veh):
        def transit(i, j, k=k):
            a = matrix_index(manager.IndexToNode(i))
            b = matrix_index(manager.IndexToNode(j))
            return int(round(times[k][a][b] * SCALE))
        callbacks.append(routing.RegisterTransitCallback(transit))
        routing.SetArcCostEvaluatorOfVehicle(callbacks[-1], k)
    horizon = int(max(data['budget_s']) * SCALE + max(data['climb_s']) * SCALE) + 1
    routing.AddDimensionWithVehicleTransits(callbacks, 0, horizon, False, 'time')
    time_dim = routing.GetDimensionOrDie('time')
    for k in range(n_veh):
        climb = int(round(data['climb_s'][k] * SCALE))
        time_dim.CumulVar(routing.Start(k)).SetRange(climb, climb)
        budget = int(round(data['budget_s'][k] * SCALE))
        time_dim.CumulVar(routing.End(k)).SetMax(climb + budget)
    for user in range(n):
        time_dim.SetCumulVarSoftUpperBound(manager.NodeToIndex(user), 0, coef[user])
    solution = routing.SolveWithParameters(guided_local_search(data['time_limit_s']))
    if solution is None:
        print(json.dumps({'routes': None, 'status': str(routing.status())}))
        return 0
    routes = []
    for k in range(n_veh):
        order = []
        index = solution.Value(routing.NextVar(routing.Start(k)))
        while not routing.IsEnd(index):
            order.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        routes.append(order)
    print(json.dumps({'routes': routes, 'status': str(routing.status())}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
