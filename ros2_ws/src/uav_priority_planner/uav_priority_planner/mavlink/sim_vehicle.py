"""
A simulated vehicle that accepts MAVLink mission uploads and records them (demos, tests).

It is MAVSDK's MissionRawServer behind an autopilot component (system 1, component 1):
a ground station that sends it a heartbeat gets heartbeats back and can upload a mission
with the MAVLink mission protocol. Each mission that arrives is added to a JSON file::

    {"format_version": 1, "url": ..., "missions": [{"result": "SUCCESS", "items": [...]}]}

with the items as ``core.mission.items_to_dicts`` writes them (NaN params as null). The
file is written at start (no mission yet) and rewritten atomically at every arrival.

Run as ``python -m uav_priority_planner.mavlink.sim_vehicle --url udpin://127.0.0.1:14540
--out received.json``; it prints one line per mission and exits 0 once ``--missions``
missions were accepted, 1 if ``--duration-s`` passes first, 2 if the URL or the output
file cannot be used.
"""

import argparse
import json
import math
import os
import queue
import sys
import time
from typing import Optional, Sequence

from ..core.errors import InvalidInputError
from ..core.mission import items_to_dicts, MissionItem

#: Version of the received-missions file format.
RECEIVED_FORMAT_VERSION = 1

_ITEM_FIELDS = ('seq', 'frame', 'command', 'current', 'autocontinue', 'param1', 'param2',
                'param3', 'param4', 'x', 'y', 'z', 'mission_type')


def _write_atomically(path: str, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and os.replace."""
    tmp = f'{path}.tmp.{os.getpid()}'
    with open(tmp, 'w', encoding='utf-8') as out:
        json.dump(data, out, indent=2, allow_nan=False)
        out.write('\n')
    os.replace(tmp, path)


def _mission_record(result_name: str, rows: list) -> dict:
    """Return the file record of one mission from the raw item fields MAVSDK gave."""
    try:
        items = [MissionItem(**row) for row in rows]
    except InvalidInputError as err:
        # Still record what came, with non-finite numbers as null (strict JSON).
        clean = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                  for k, v in row.items()} for row in rows]
        return {'result': result_name, 'error': str(err), 'items': clean}
    return {'result': result_name, 'items': items_to_dicts(items)}


def _forward_log(level, message: str, _file: Optional[str], _line: int) -> bool:
    """Send MAVSDK's log lines (info and above) to stderr, keeping stdout for our lines."""
    if int(level) >= 1:
        print(f'mavsdk [{level.name}]: {message}', file=sys.stderr, flush=True)
    return True


def run_vehicle(url: str, out_path: str, duration_s: float, expect_missions: int = 1) -> int:
    """
    Run the vehicle until ``expect_missions`` missions arrived or ``duration_s`` passed.

    Parameters
    ----------
    url
        MAVSDK connection URL to listen on, e.g. 'udpin://127.0.0.1:14540'.
    out_path
        JSON file of the received missions (see the module docstring).
    duration_s
        Longest run [s], > 0.
    expect_missions
        Number of accepted (result SUCCESS) missions after which to stop, >= 1.

    Returns
    -------
    int
        0 once ``expect_missions`` missions were accepted, 1 if time ran out first, 2 if
        the arguments or the URL are invalid or ``out_path`` cannot be written.

    """
    if not (isinstance(duration_s, (int, float)) and 0.0 < duration_s < math.inf):
        print(f'vehicle: duration_s must be finite and > 0, got {duration_s!r}',
              file=sys.stderr, flush=True)
        return 2
    if not isinstance(expect_missions, int) or expect_missions < 1:
        print(f'vehicle: expect_missions must be an integer >= 1, got {expect_missions!r}',
              file=sys.stderr, flush=True)
        return 2
    from mavsdk import ComponentType, Configuration, ConnectionResult, log_subscribe, Mavsdk
    from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

    deadline = time.monotonic() + duration_s
    arrivals = queue.Queue()

    def on_mission(result, plan, _user_data) -> None:
        # MAVSDK's thread: copy the fields and hand them over; the main thread does the I/O.
        rows = [{name: getattr(item, name) for name in _ITEM_FIELDS}
                for item in plan.mission_items]
        arrivals.put((result.name, rows))

    log_subscribe(_forward_log)
    config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    mavsdk = Mavsdk(config)
    try:
        connection = mavsdk.add_any_connection(url)
        if connection != ConnectionResult.SUCCESS:
            print(f'vehicle: cannot listen on {url!r}: {connection.name}', file=sys.stderr,
                  flush=True)
            return 2
        server = MissionRawServer(mavsdk.server_component())
        server.subscribe_incoming_mission(on_mission)
        record = {'format_version': RECEIVED_FORMAT_VERSION, 'url': url, 'missions': []}
        try:
            _write_atomically(out_path, record)
        except OSError as err:
            print(f'vehicle: cannot write {out_path!r}: {err}', file=sys.stderr, flush=True)
            return 2
        print(f'vehicle: listening on {url}', flush=True)
        accepted = 0
        while accepted < expect_missions:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            try:
                result_name, rows = arrivals.get(timeout=remaining)
            except queue.Empty:
                break
            record['missions'].append(_mission_record(result_name, rows))
            _write_atomically(out_path, record)
            print(f'vehicle: mission {len(record["missions"])}: {len(rows)} items '
                  f'({result_name})', flush=True)
            accepted += result_name == 'SUCCESS'
        if accepted < expect_missions:
            print(f'vehicle: {accepted} of {expect_missions} missions within {duration_s:g} s',
                  flush=True)
            return 1
        return 0
    finally:
        # Releases the server plugin and its subscription too (MissionRawServer's own
        # unsubscribe_incoming_mission calls the wrong C function in mavsdk 4.1.0).
        mavsdk.destroy()
        config.destroy()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the simulated vehicle from the command line.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status of :func:`run_vehicle` (130 on Ctrl-C).

    """
    parser = argparse.ArgumentParser(
        prog='sim_vehicle',
        description='Simulated MAVLink vehicle (MAVSDK MissionRawServer) that records the '
                    'missions uploaded to it.')
    parser.add_argument('--url', default='udpin://127.0.0.1:14540',
                        help='MAVSDK connection URL to listen on (default: %(default)s)')
    parser.add_argument('--out', required=True,
                        help='JSON file the received missions are written to')
    parser.add_argument('--duration-s', type=float, default=60.0,
                        help='stop after this many seconds [s] (default: %(default)s)')
    parser.add_argument('--missions', type=int, default=1,
                        help='stop after this many accepted missions (default: %(default)s)')
    args = parser.parse_args(argv)
    try:
        return run_vehicle(args.url, args.out, args.duration_s, args.missions)
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
