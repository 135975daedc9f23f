"""The default optimizer: tours checked independently, against Algorithm 6 and the exact DP."""

import os
import subprocess
import sys
import textwrap

from box_scenes import check, one_node_each, problem, run, with_areas
import numpy as np
import pytest

from uav_priority_planner.core.optimize.alg6 import solve_alg6
from uav_priority_planner.core.optimize.default import solve_default
from uav_priority_planner.core.optimize.exact import solve_exact
from uav_priority_planner.core.optimize.travel import StraightLineTravel


@pytest.mark.parametrize('seed', [3, 5, 7])
def test_default_passes_the_checker_and_beats_alg6(seed):
    # Counted work, not wall-clock time (these machines are shared): 3 restarts of the
    # default (about 0.1 s here) against 300 iterations of Algorithm 6 (about 1 s).
    pb, cfg = problem(seed, iterations=300, time_limit_s=600.0)
    r6 = run(solve_alg6, pb, cfg)
    assert r6.status == 'completed' and r6.iterations == 300
    seen = []
    rd = run(solve_default, pb, cfg, seen.append, iterations=3)
    assert rd.status == 'completed' and rd.iterations == 3
    assert rd.success and rd.feasible and rd.tour is not None
    check(rd.tour, pb)
    assert rd.tour.mission_time_s <= cfg.uav.t_max_s
    assert rd.tour.objective <= r6.tour.objective + 1e-9
    assert seen and all(p.iterations_total == 3 and p.stage == 'optimizing' for p in seen)
    bests = [p.best_objective_s for p in seen]
    assert all(y <= x + 1e-9 for x, y in zip(bests, bests[1:]))      # best so far only falls
    assert bests[-1] == pytest.approx(rd.tour.objective)


def test_deterministic_per_seed_when_the_time_limit_does_not_bind():
    pb, cfg = problem(5, n_users=6, iterations=4, time_limit_s=600.0)
    a = run(solve_default, pb, cfg)
    b = run(solve_default, pb, cfg)
    assert a.status == b.status == 'completed' and a.iterations == 4
    assert a.tour.objective == b.tour.objective
    assert np.array_equal(a.tour.path_m, b.tour.path_m)
    assert a.tour.service == b.tour.service


@pytest.mark.parametrize('seed', [2, 4])
def test_one_valid_node_per_user_gives_the_exact_optimum(seed):
    pb, cfg = problem(seed, n_users=7, iterations=3, time_limit_s=600.0)
    single = with_areas(pb, one_node_each(pb.areas, np.random.default_rng(seed)))
    rd = run(solve_default, single, cfg, en_route=False)
    station, altitude = single.vehicle.station_m, single.vehicle.altitude_m
    speed = cfg.uav.speed_mps
    climb = (altitude - station[2]) / speed
    w = np.array([a.user.w for a in single.areas]) ** cfg.planner.iw
    above = [station[0], station[1], altitude]
    pts = np.vstack([a.points_xyz_m for a in single.areas])
    ex = solve_exact(StraightLineTravel(speed).times_s(above, pts), np.ones(len(w), int), w,
                     t_max_s=cfg.uav.t_max_s - 2 * climb)
    assert ex.success
    assert rd.tour.objective == pytest.approx(ex.objective + climb * w.sum(), rel=1e-9)
    check(rd.tour, single)
    # With en-route service allowed the objective can only fall.
    full = run(solve_default, single, cfg)
    assert full.tour.objective <= rd.tour.objective + 1e-9
    check(full.tour, single)


def test_tight_energy_budget_is_respected_or_reported():
    pb, cfg = problem(3, n_users=6, iterations=3, time_limit_s=600.0)
    free = run(solve_default, pb, cfg)
    tight = with_areas(pb, t_max_s=free.tour.mission_time_s * 0.999)
    r = run(solve_default, tight, cfg)
    assert r.success and r.tour is not None
    assert r.feasible == (r.tour.mission_time_s <= tight.vehicle.t_max_s)
    r = run(solve_default, with_areas(pb, t_max_s=20.0), cfg)
    assert r.success and not r.feasible and 'exceeds t_max' in r.message


def test_local_search_orders_many_users():
    pb, cfg = problem(6, n_users=20, iterations=2, time_limit_s=600.0)
    assert pb.n > 14                                             # beyond the exact DP
    r = run(solve_default, pb, cfg)
    assert r.success and r.tour is not None
    check(r.tour, pb)


def test_a_plan_compiles_no_kernel_beyond_the_warm_up():
    # The kernels are compiled (or loaded from numba's cache) by warm_up() before the clock
    # starts; a call with other argument types (a read-only array, another dtype) would
    # compile again inside the time limit. In a fresh process: the signatures after a solve
    # are the warm-up's.
    code = textwrap.dedent("""
        from box_scenes import problem, run
        from uav_priority_planner.core.optimize import kernels
        from uav_priority_planner.core.optimize.default import solve_default
        kernels.warm_up()
        compiled = [kernels.latency_dp, kernels.evaluate, kernels.local_search,
                    kernels.refine_points, kernels.better]
        before = [list(k.signatures) for k in compiled]
        for seed, n in ((3, 8), (6, 20)):         # exact order, and the local search
            pb, cfg = problem(seed, n_users=n, iterations=2, time_limit_s=600.0)
            assert run(solve_default, pb, cfg).success
        after = [list(k.signatures) for k in compiled]
        assert after == before, [(k.__name__, s) for k, s in zip(compiled, after)]
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
