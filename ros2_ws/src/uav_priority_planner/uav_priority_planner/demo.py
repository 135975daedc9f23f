"""
``uav-planner demo``: the main job end to end on the embedded Helsinki map.

1. A seeded scenario: users on open ground, the station on the roof nearest the map centre
   (written to users.csv and scenario.yaml, reusable with ``uav-planner plan``).
2. A MAVSDK vehicle (MissionRawServer) on loopback, in a subprocess.
3. The four nodes (map_server, user_registry, planner, mavlink_bridge) in this process.
4. A client registers the users, asks for a plan (action feedback printed), uploads it.
5. Prints what the vehicle received and the summary; writes plan.json and plan.png.
"""

import json
import os
import pathlib
import random
import sys
import time

from .core.config import load_config
from .core.geometry.los import LosIndex
from .core.maps import default_map_path, load_map
from .core.mission import items_from_dicts, mission_items_from_plan
from .core.plan import plan_summary
from .core.scenario import random_users, roof_station_xy, write_scenario_config
from .core.service_area import service_area_grid
from .core.users_io import write_users_csv
from .mavlink.sim_vehicle import VehicleProcess
from .ros.bringup import graph_session
from .ros.conversions import msg_to_plan


def run_demo(out_dir: str, n_users: int = 12, seed: int = 0) -> int:
    """Run the demo (see the module docstring); return the exit code."""
    t0 = time.monotonic()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    map_path = str(default_map_path())
    base = load_config(None, {'planner.seed': seed})
    obstacle_map = load_map(map_path, base.buildings)
    users = random_users(obstacle_map, n_users, seed)
    sx, sy = roof_station_xy(obstacle_map)
    write_users_csv(out / 'users.csv', users, obstacle_map.origin)
    write_scenario_config(out / 'scenario.yaml', obstacle_map.origin, (sx, sy), seed)
    config = load_config(out / 'scenario.yaml')
    print(f'[demo] map {map_path}: {len(obstacle_map.buildings)} buildings as '
          f'{len(obstacle_map.cuboids)} cuboids; {n_users} users, '
          f'station at ({sx:.0f}, {sy:.0f}) m on a roof', flush=True)

    received_path = out / 'vehicle_received.json'
    received_path.unlink(missing_ok=True)
    # It starts while the graph does: the upload waits for its heartbeat.
    vehicle = VehicleProcess(received_path, duration_s=300.0, start_timeout_s=None)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = int(os.environ.get('ROS_DOMAIN_ID', random.randint(1, 100)))
    try:
        with graph_session(config, map_path, vehicle.url, domain,
                           'demo_client') as (_, client):
            same, plan = _run_session(client, users, domain, vehicle, received_path)
    finally:
        vehicle.stop()
    if plan is None:
        return 1
    plan.write_json(out / 'plan.json')
    los = LosIndex(obstacle_map.prisms)
    areas = [service_area_grid(u, config.link, plan.altitude_m, config.service_area.grid_spacing_m,
                               los) for u in users]
    from .view.png import plot_plan
    plot_plan(plan, obstacle_map, areas, out / 'plan.png')
    print('[demo] summary')
    print(plan_summary(plan))
    print(f'[demo] wrote {out / "plan.json"}, {out / "plan.png"}, {out / "users.csv"}, '
          f'{out / "scenario.yaml"}, {received_path} in {time.monotonic() - t0:.1f} s')
    return 0 if same and plan.feasible else 1


def _run_session(client, users, domain, vehicle, received_path):
    """Register, plan, upload; return (vehicle holds what was sent, core plan or None)."""
    client.wait_for_services()
    reply = client.register(users)
    client.wait_for_users(len(users))
    print(f'[demo] registered {reply.accepted} users (ROS domain {domain})', flush=True)

    def show(fb):
        print(f'[demo] plan_mission: {fb.stage} {fb.iteration}/{fb.iterations_total}, '
              f'best objective {fb.best_objective:.1f} s, {fb.elapsed_s:.1f} s', flush=True)

    # The planner throttles its feedback: show the last of the service areas, the first of
    # the optimizer and, once the result is in, the optimizer's last.
    last = {}

    def on_feedback(fb):
        if fb.stage == 'optimizing' and 'optimizing' not in last or (
                fb.stage == 'service_areas' and fb.iteration == fb.iterations_total):
            show(fb)
        last[fb.stage] = fb

    _, result = client.plan(on_feedback=on_feedback)
    if 'optimizing' in last:
        show(last['optimizing'])
    if not result.plan.waypoints:
        print(f'[demo] planning failed: {result.error_msg}', file=sys.stderr)
        return False, None
    plan = msg_to_plan(result.plan)
    upload = client.upload()
    print(f'[demo] upload_mission (action): success={upload.success}, {upload.items_sent} '
          f'items in {upload.elapsed_s:.2f} s: {upload.error_msg}', flush=True)
    if not upload.success:
        return False, None
    vehicle.proc.wait(timeout=10.0)  # it exits --linger-s (3 s) after the mission came
    sent = mission_items_from_plan(plan)
    got = items_from_dicts(json.loads(received_path.read_text())['missions'][0]['items'])
    same = len(sent) == len(got) and all(a.same_as(b) for a, b in zip(sent, got))
    print(f'[demo] vehicle (MAVSDK MissionRawServer) received {len(got)} items; identical to '
          f'the {len(sent)} sent: {"yes" if same else "NO"}')
    for item in got:
        print(f'         seq {item.seq:2d} cmd {item.command:3d} frame {item.frame} '
              f'lat {item.x / 1e7:.7f} lon {item.y / 1e7:.7f} alt {item.z:6.1f} m')
    return same, plan
