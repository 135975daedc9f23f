"""
Benchmark: a verified mission upload over MAVLink on loopback, with and without 20 % loss.

The vehicle is MAVSDK's MissionRawServer (``mavlink.sim_vehicle``, a subprocess on
127.0.0.1); the ground station is ``mavlink.upload.upload_mission`` with its default
(QGroundControl) timeouts and retries, verification by download included. Prints:

- the median time [s] of uploading and verifying a 50-waypoint mission (53 items) directly,
  and through ``mavlink.fault_proxy.FaultProxy`` with 20 % loss, 2 % duplicates and 5 %
  reordering (seeded), ``--runs`` runs each;
- the fault-proxy tally: every upload through the proxy (the timed ones and ``--tally``
  more, of a 12-item mission), each a different mission, and for each whether the vehicle
  then holds it (its received-missions file): completed (success, and the vehicle holds it),
  failed with an error, false successes (success, and the vehicle does not hold it: must be 0).

Nothing here asserts a time. Exits 0 when there was no false success, 1 otherwise.
Run from the repo root, on the source tree:

    PYTHONPATH=ros2_ws/src/uav_priority_planner:$PYTHONPATH python bench/bench_upload.py
"""

import argparse
import pathlib
import shutil
import statistics
import sys
import tempfile

from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.mission import mission_items_from_plan
from uav_priority_planner.core.plan import Plan, Waypoint
from uav_priority_planner.mavlink.fault_proxy import FaultProxy
from uav_priority_planner.mavlink.sim_vehicle import VehicleProcess
from uav_priority_planner.mavlink.upload import upload_mission, UploadConfig

#: Bound of one upload [s].
UPLOAD_TIMEOUT_S = 120.0


def make_plan(waypoints: int, shift_m: float) -> Plan:
    """Return a plan of ``waypoints`` airborne waypoints on a 40 m grid, moved by ``shift_m``."""
    station = (0.0, 0.0, 0.0)
    flown = [Waypoint(0.0, 0.0, 60.0, 0.0)] + [
        Waypoint(40.0 * (k % 10) + shift_m, 40.0 * (k // 10), 60.0, 2.0 * k)
        for k in range(1, waypoints)]
    return Plan(origin=GeodeticOrigin(60.1716, 24.9443, 20.0), altitude_m=60.0,
                speed_mps=10.0, t_max_s=3600.0, iw=0.5, station_m=station, link=LinkConfig(),
                waypoints=tuple([Waypoint(*station, 0.0)] + flown + [Waypoint(*station, 0.0)]),
                users=(), objective=0.0, mission_time_s=600.0, feasible=True)


def main() -> int:
    """Run the benchmark; return 0 if there was no false success."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=3, help='timed uploads per condition')
    parser.add_argument('--tally', type=int, default=10,
                        help='more uploads through the proxy (12 items) for the tally')
    parser.add_argument('--waypoints', type=int, default=50)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    tmp = pathlib.Path(tempfile.mkdtemp(prefix='bench_upload_'))
    vehicle = VehicleProcess(tmp / 'received.json', duration_s=3000.0, missions=0,
                             start_timeout_s=30.0)
    params = UploadConfig()
    shift = [0.0]
    outcomes = []

    def upload(url: str, waypoints: int, through_proxy: bool):
        shift[0] += 1.0  # a different mission every time
        items = mission_items_from_plan(make_plan(waypoints, shift[0]))
        result = upload_mission(url, items, timeout_s=UPLOAD_TIMEOUT_S, params=params)
        holds = vehicle.holds(items, 5.0 if result.success else 0.5)
        if through_proxy:
            outcomes.append((result, holds))
        return items, result, holds

    try:
        direct, lossy = [], []
        n_items = 0
        for _ in range(args.runs):
            items, result, holds = upload(vehicle.url, args.waypoints, False)
            n_items = len(items)
            if result.success and holds:
                direct.append(result.elapsed_s)
            else:
                print(f'direct upload failed: {result.error}: {result.message}')
        with FaultProxy(vehicle.port, loss=0.2, duplicate=0.02, reorder=0.05, seed=args.seed,
                        max_packets=10 ** 6, duration_s=3000.0) as proxy:
            url = f'udpout:127.0.0.1:{proxy.port}'
            for _ in range(args.runs):
                _, result, holds = upload(url, args.waypoints, True)
                if result.success and holds:
                    lossy.append(result.elapsed_s)
                else:
                    print(f'lossy upload not completed: {result.error}: {result.message}')
            for _ in range(args.tally):
                upload(url, 9, True)
            tally = proxy.tally
    finally:
        vehicle.stop()
        shutil.rmtree(tmp, ignore_errors=True)

    def median(times):
        return f'{statistics.median(times):.2f} s' if times else 'n/a'

    print(f'{args.waypoints}-waypoint mission ({n_items} items), upload + verification by '
          f'download, MAVSDK vehicle on loopback, default UploadConfig:')
    print(f'  no loss:            median {median(direct)} of {len(direct)} runs '
          f'({", ".join(f"{t:.2f}" for t in direct)})')
    print(f'  20 % loss (proxy):  median {median(lossy)} of {len(lossy)} completed runs '
          f'({", ".join(f"{t:.2f}" for t in lossy)})')
    completed = sum(1 for r, holds in outcomes if r.success and holds)
    false = sum(1 for r, holds in outcomes if r.success and not holds)
    failed = [r for r, _ in outcomes if not r.success]
    print(f'fault proxy (20 % loss, 2 % duplicated, 5 % reordered, seed {args.seed}): '
          f'{len(outcomes)} uploads attempted, {completed} completed, {len(failed)} failed with '
          f'an error, {false} false successes')
    for r in failed:
        print(f'  failed ({r.error}) after {r.elapsed_s:.1f} s: {r.message}')
    print(f'  datagrams: {tally.to_vehicle} to the vehicle, {tally.to_gcs} to the ground '
          f'station; {tally.dropped} dropped, {tally.duplicated} duplicated, {tally.delayed} '
          'reordered')
    return 0 if false == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
