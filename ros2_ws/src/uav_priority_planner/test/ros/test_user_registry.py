"""
The user_registry node under a crash, a load, bad input and a replayed bag; its parameters.

Registries run as processes of their own (``python -c ... user_registry.main()``, like the
installed executable) on this test's ROS domain, DDS on loopback (``ros_env``). A probe node
in this process calls the services, publishes ``user_reports`` and reads the latched
``users`` set. No assertion depends on timing: waits are bounded and fail with what was seen.
"""

import math
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time

from bag_recorder import BagRecorder
from hypothesis import given, HealthCheck, Phase, settings, strategies as st
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from registry_v1 import make_v1_database
from rosbags.rosbag2 import Reader
from uav_planner_msgs.msg import (Cuboid, GroundUser as GroundUserMsg, GroundUserArray,
                                  ObstacleMap)
from uav_planner_msgs.srv import RegisterUsers, RemoveUsers

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.registry_store import MAX_ID_BYTES, RegistryStore
from uav_priority_planner.ros.client import PlannerClient
from uav_priority_planner.ros.qos import LATCHED, REPORT_QUEUE_DEPTH, REPORTS
from uav_priority_planner.ros.user_registry import UserRegistry

pytestmark = pytest.mark.ros

S = 1_000_000_000   # ns per s

_MAIN = ('import sys; from uav_priority_planner.ros.user_registry import main; '
         'sys.exit(main())')


# -- helpers ------------------------------------------------------------------------------

class Registry:
    """A user_registry process; its output goes to ``log_path``."""

    def __init__(self, env, log_path, database_path='', params=()):
        args = [sys.executable, '-c', _MAIN, '--ros-args']
        if database_path:
            args += ['-p', f'database_path:={database_path}']
        for p in params:
            args += ['-p', p]
        self.log_path = log_path
        self.started_ns = time.time_ns()
        with open(log_path, 'a') as log:
            self.proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        if self.alive():
            os.kill(self.proc.pid, signal.SIGKILL)

    def stop(self) -> int:
        """SIGINT, as Ctrl-C; return the exit code (killed after 20 s)."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise

    def log(self) -> str:
        with open(self.log_path) as f:
            return f.read()


def _cdr_header(raw: bytes):
    """Return (header stamp [ns], number of users) of a serialized GroundUserArray."""
    assert raw[1] == 1, 'expected little-endian CDR'
    sec, nanosec, frame_len = struct.unpack_from('<iII', raw, 4)
    offset = (16 + frame_len + 3) & ~3
    return sec * S + nanosec, struct.unpack_from('<I', raw, offset)[0]


def _state(msg: GroundUserArray) -> dict:
    """Return {id: (x, y, z, w, report time [ns], version)}; asserts that ids are unique."""
    state = {u.id: (u.position.x, u.position.y, u.position.z, u.priority,
                    u.header.stamp.sec * S + u.header.stamp.nanosec, u.version)
             for u in msg.users}
    assert len(state) == len(msg.users), 'an id is twice in users'
    assert [u.id for u in msg.users] == sorted(state)
    return state


def _user(uid, x=0.0, y=0.0, z=0.0, w=0.5, stamp_ns=0, frame='map', dwell_s=0.0):
    msg = GroundUserMsg(id=uid, priority=w, dwell_s=dwell_s)
    msg.position.x, msg.position.y, msg.position.z = x, y, z
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, S)
    return msg


class Probe:
    """A node in this process: service clients, a user_reports publisher, the users set."""

    def __init__(self, domain_id: int, context=None):
        self.own_context = context is None
        self.context = Context() if context is None else context
        if self.own_context:
            rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('registry_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.register = self.node.create_client(RegisterUsers, 'register_users')
        self.remove = self.node.create_client(RemoveUsers, 'remove_users')
        self.reports = self.node.create_publisher(GroundUserMsg, 'user_reports', REPORTS)
        self.raw = None
        self.node.create_subscription(GroundUserArray, 'users', self._on_users, LATCHED,
                                      raw=True)

    def _on_users(self, raw: bytes) -> None:
        self.raw = raw

    def state(self) -> dict:
        return _state(deserialize_message(self.raw, GroundUserArray))

    def spin_until(self, predicate, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f'{what}: not reached within {timeout_s} s')
            self.executor.spin_once(timeout_sec=0.02)

    def wait_state(self, expected: dict, timeout_s: float = 10.0) -> dict:
        """Spin until users equals ``expected``; return it (or fail showing the difference)."""
        deadline = time.monotonic() + timeout_s
        while True:
            state = self.state() if self.raw is not None else None
            if state == expected:
                return state
            if time.monotonic() > deadline:
                have = set(state or ())
                raise AssertionError(
                    f'users differ after {timeout_s} s: missing {sorted(set(expected) - have)[:5]}'
                    f', extra {sorted(have - set(expected))[:5]}, differing '
                    f'{[k for k in have & set(expected) if state[k] != expected[k]][:5]}')
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for_registry(self, started_ns: int, timeout_s: float = 60.0) -> None:
        """Wait for a users message published by a registry started at ``started_ns``."""
        self.spin_until(lambda: self.raw is not None and _cdr_header(self.raw)[0] >= started_ns,
                        timeout_s, 'users from the new registry')
        for client in (self.register, self.remove):
            assert client.wait_for_service(timeout_sec=timeout_s)

    def call(self, client, request, alive=lambda: True, timeout_s: float = 20.0):
        """
        Call a service; return the response, or None if ``alive()`` turns False first.

        The request is sent again every 2 s (a server that has just started may miss the
        first). A registration sent twice is answered the same (an equal report is
        "unchanged"), a removal is not: ``self.resent`` says whether this call was sent
        more than once, so that a removal's "not registered" for its own ids can be told
        from a lost user (the state checks after each call catch a real loss either way).
        """
        deadline = time.monotonic() + timeout_s
        self.resent = False
        sends = 0
        while time.monotonic() < deadline:
            sends += 1
            self.resent = sends > 1
            future = client.call_async(request)
            resend = time.monotonic() + 2.0
            while not future.done() and alive() and time.monotonic() < resend:
                self.executor.spin_once(timeout_sec=0.005)
            if future.done():
                return future.result()
            if not alive():
                return None
        raise AssertionError(f'no answer from {client.srv_name} within {timeout_s} s')

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        if self.own_context:
            rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe(ros_env):
    p = Probe(int(ros_env['ROS_DOMAIN_ID']))
    yield p
    p.close()


class Model:
    """The registry's rules written again, for the tests' expected sets."""

    def __init__(self):
        self.live = {}          # id -> (x, y, z, w, stamp, version)
        self.removed = {}       # id -> (removal time, version)

    def version(self, uid):
        if uid in self.live:
            return self.live[uid][5]
        return self.removed.get(uid, (0, 0))[1]

    def upsert(self, uid, x, y, z, w, stamp):
        """Apply one valid entry; return 'accepted', 'unchanged' or 'stale'."""
        if uid in self.removed:
            if stamp <= self.removed[uid][0]:
                return 'stale'
            version = self.removed.pop(uid)[1] + 1
        elif uid in self.live:
            cur = self.live[uid]
            if stamp < cur[4]:
                return 'stale'
            if stamp == cur[4] and (x, y, z, w) == cur[:4]:
                return 'unchanged'
            version = cur[5] + 1
        else:
            version = 1
        self.live[uid] = (x, y, z, w, stamp, version)
        return 'accepted'

    def remove(self, uid, now_ns):
        cur = self.live.pop(uid)
        self.removed[uid] = (max(now_ns, cur[4]), cur[5] + 1)


# -- crash safety ---------------------------------------------------------------------------

CRASH_RUNS = 3


def test_sigkill_during_registrations_keeps_every_acknowledged_one(ros_env, tmp_path, probe):
    db = str(tmp_path / 'users.db')
    log = tmp_path / 'registry.log'
    rng = random.Random(17)
    model = Model()
    base = (time.time_ns() // S - 100_000) * S
    k = 0
    counts = []
    registry = Registry(ros_env, log, db)
    try:
        probe.wait_for_registry(registry.started_ns)
        for run in range(CRASH_RUNS):
            # The kill comes at a random moment after the run's first acknowledged call.
            killer = threading.Timer(rng.uniform(0.3, 1.2), registry.kill)
            acked = 0
            in_flight = None
            while registry.alive():
                k += 1
                if k % 5 == 0 and len(model.live) > 2:
                    ids = rng.sample(sorted(model.live), 2)
                    op = ('remove', ids)
                    request = RemoveUsers.Request(ids=ids)
                else:
                    entries = [(f'c{k}-{j}', float(k), float(j), 0.0, (j + 1) / 4.0,
                                base + k * S + j) for j in range(3)]
                    for uid in rng.sample(sorted(model.live), min(2, len(model.live))):
                        entries.append((uid, -float(k), 1.0, 2.0, 1.0, base + k * S + 9))
                    op = ('register', entries)
                    request = RegisterUsers.Request(users=[_user(u, x, y, z, w, t)
                                                           for u, x, y, z, w, t in entries])
                client = probe.remove if op[0] == 'remove' else probe.register
                response = probe.call(client, request, alive=registry.alive)
                if response is None:
                    in_flight = op
                    break
                _apply(model, op, time.time_ns(), response, probe.resent)
                acked += 1
                if acked == 1:
                    killer.start()
            assert acked >= 1, f'run {run}: the registry died by itself: {registry.log()[-2000:]}'
            killer.join()
            registry.proc.wait(timeout=10)
            assert registry.proc.returncode == -signal.SIGKILL
            registry = Registry(ros_env, log, db)
            probe.wait_for_registry(registry.started_ns)
            state = probe.state()
            before = dict(model.live)
            committed = False
            if state != before and in_flight is not None:
                _apply(model, in_flight, registry.started_ns, None)
                committed = True
            assert state == model.live, f'run {run}: after {acked} acknowledged calls'
            assert state == before or committed
            counts.append((acked, committed, len(state)))
    finally:
        registry.stop()
    print(f'\n[crash] {CRASH_RUNS} SIGKILLs of user_registry: (calls acknowledged before the '
          f'kill, call in flight stored, users after restart) = {counts}')
    assert all(c[0] >= 1 for c in counts)


def _apply(model, op, now_ns, response, resent=False):
    """
    Apply an acknowledged (or in-flight, ``response`` None) call; check its response.

    A removal sent twice (``resent``) may be answered "not registered" for ids that its
    first copy removed: then removed + not found must cover every id.
    """
    kind, items = op
    if kind == 'remove':
        for uid in items:
            model.remove(uid, now_ns)
        if response is not None and not resent:
            assert response.removed == len(items) and response.error_code == 0
        elif response is not None:
            not_found = [r for r in response.rejection_reasons if 'not registered' in r]
            assert response.removed + len(not_found) == len(items), response.error_msg
        return
    for uid, x, y, z, w, t in items:
        assert model.upsert(uid, x, y, z, w, t) == 'accepted'
    if response is not None:
        assert response.error_code == 0, response.error_msg
        assert list(response.accepted_ids) == [e[0] for e in items]
        assert list(response.versions) == [model.version(e[0]) for e in items]


# -- load -----------------------------------------------------------------------------------

N_REPORTS = 10_000
BURST = REPORT_QUEUE_DEPTH
UPDATES_PER_BURST = 200


def test_ten_thousand_reports_in_bursts_end_in_exactly_the_expected_set(ros_env, tmp_path,
                                                                        probe):
    db = str(tmp_path / 'load.db')
    registry = Registry(ros_env, tmp_path / 'registry.log', db)
    base = (time.time_ns() // S - 100_000) * S
    bursts, expected, new_ids = [], {}, []
    sent = 0
    while sent < N_REPORTS:
        # Updates of the previous burst's users first, then new users: when the last new
        # user is in the set, the whole burst has been stored (one ordered stream).
        burst = []
        for uid in new_ids[-BURST:][:UPDATES_PER_BURST] if bursts else []:
            x, y, z, w, t, v = expected[uid]
            burst.append(_user(uid, x + 0.5, y, z, w / 2.0, t + S))
            expected[uid] = (x + 0.5, y, z, w / 2.0, t + S, v + 1)
        while len(burst) < BURST:
            n = len(new_ids)
            uid = f'load-{n:05d}'
            t = base + n
            burst.append(_user(uid, float(n % 1000), float(n // 1000), 0.25, 1.0 / (1 + n % 7),
                               t))
            expected[uid] = (float(n % 1000), float(n // 1000), 0.25, 1.0 / (1 + n % 7), t, 1)
            new_ids.append(uid)
        bursts.append((burst, len(new_ids)))
        sent += len(burst)
    try:
        probe.wait_for_registry(registry.started_ns)
        probe.spin_until(lambda: probe.reports.get_subscription_count() > 0, 30.0,
                         'user_reports subscriber')
        publish_s = 0.0
        t0 = time.monotonic()
        for burst, count_after in bursts:
            t_burst = time.monotonic()
            for msg in burst:
                probe.reports.publish(msg)
            publish_s += time.monotonic() - t_burst
            probe.spin_until(lambda: _cdr_header(probe.raw)[1] >= count_after, 60.0,
                             f'{count_after} users (have {_cdr_header(probe.raw)[1]})')
        held_s = time.monotonic() - t0
        state = probe.wait_state(expected, timeout_s=10.0)
        assert len(state) == len(new_ids)
        assert registry.alive()
    finally:
        rc = registry.stop()
    assert rc == 0, registry.log()[-2000:]
    store = RegistryStore(db)
    on_disk = {r.user_id: (r.user.x_m, r.user.y_m, r.user.z_m, r.user.w, r.stamp_ns, r.version)
               for r in store.users()}
    store.close()
    assert on_disk == expected
    print(f'\n[load] {sent} reports ({len(new_ids)} users, {sent - len(new_ids)} updates) in '
          f'{len(bursts)} bursts of {BURST}: held {sent / held_s:.0f} reports/s end to end '
          f'(stored, fsynced, republished); the publisher alone {sent / publish_s:.0f} '
          f'reports/s; lost 0 (exact set compared, on the topic and on disk)')


# -- bad input ------------------------------------------------------------------------------

POOL = ['a', 'b', 'c', 'd']
BAD_IDS = ['', ' ', '\t\n', 'x' * 10_000, 'e' * (MAX_ID_BYTES + 1), '\u00e9' * 129]
ODD_FLOATS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e6, 10000.0, 10000.001, -100.0,
              -100.5, 1000.0, 5e-324, -0.0]
ODD_PRIORITIES = [0.0, -0.0, 1.0, 1.0000001, math.nan, math.inf, -1.0, 1e308, 5e-324]
FRAMES = ['map', 'map', '', 'odom', 'MAP', 'x' * 300]
FUZZ_NOW_S = time.time_ns() // S
FUZZ_BASE_S = FUZZ_NOW_S - 100_000
PAST_SECS = [FUZZ_BASE_S + i for i in range(4)]
ODD_SECS = [-1, -2 ** 31, 2 ** 31 - 1, FUZZ_NOW_S + 7200]
NSECS = [0, 0, 1, 999_999_999, 1_000_000_000, 2 ** 32 - 1]

_ids = st.one_of(st.sampled_from(POOL), st.sampled_from(BAD_IDS),
                 st.text(st.characters(blacklist_characters='\x00'), max_size=6))
_coord = st.one_of(st.floats(-200.0, 200.0), st.sampled_from(ODD_FLOATS))
_prio = st.one_of(st.floats(0.01, 1.0), st.sampled_from(ODD_PRIORITIES))
_entry = st.tuples(_ids, _coord, _coord, _coord, _prio, st.sampled_from(FRAMES),
                   st.one_of(st.sampled_from(PAST_SECS), st.sampled_from(ODD_SECS)),
                   st.sampled_from(NSECS))
_ops = st.one_of(st.tuples(st.just('register'), st.lists(_entry, max_size=6)),
                 st.tuples(st.just('report'), st.lists(_entry, min_size=1, max_size=4)),
                 st.tuples(st.just('remove'), st.lists(st.one_of(_ids, st.sampled_from(POOL)),
                                                       max_size=4)))


def _valid_id(uid):
    return isinstance(uid, str) and bool(uid.strip()) and len(uid.encode()) <= MAX_ID_BYTES


def _entry_is_valid(entry, now_s):
    uid, x, y, z, w, frame, sec, nsec = entry
    return (_valid_id(uid) and frame in ('', 'map')
            and all(math.isfinite(v) for v in (x, y, z, w)) and 0.0 < w <= 1.0
            and -10000.0 <= x <= 10000.0 and -10000.0 <= y <= 10000.0 and -100.0 <= z <= 1000.0
            and sec >= 0 and 0 <= nsec < S and sec * S + nsec <= (now_s + 60) * S)


def _entry_msg(entry):
    uid, x, y, z, w, frame, sec, nsec = entry
    msg = _user(uid, x, y, z, w, frame=frame)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
    return msg


def test_malformed_messages_and_requests_are_rejected_and_change_nothing(ros_env, tmp_path,
                                                                         probe):
    registry = Registry(ros_env, tmp_path / 'registry.log')
    model = Model()
    seen = {'topic_rejected': 0, 'register': 0, 'report': 0, 'remove': 0}
    sentinel = [0]

    def register(entries):
        response = probe.call(probe.register,
                              RegisterUsers.Request(users=[_entry_msg(e) for e in entries]))
        counts = {}
        for e in entries:
            counts[e[0]] = counts.get(e[0], 0) + 1
        accepted, rejected, statuses = [], [], set()
        for e in entries:
            uid = e[0]
            if not _entry_is_valid(e, FUZZ_NOW_S) or counts[uid] > 1:
                status = 'invalid'
            else:
                status = model.upsert(uid, *e[1:5], e[6] * S + e[7])
            statuses.add(status)
            (accepted if status in ('accepted', 'unchanged') else rejected).append(uid)
        assert list(response.accepted_ids) == accepted and response.accepted == len(accepted)
        assert list(response.versions) == [model.version(u) for u in accepted]
        assert list(response.rejected_ids) == rejected
        assert len(response.rejection_reasons) == len(rejected)
        assert all(len(r) > 10 for r in response.rejection_reasons)
        code = (RegisterUsers.Response.ERROR_INVALID_INPUT if 'invalid' in statuses
                else RegisterUsers.Response.ERROR_STALE if 'stale' in statuses else 0)
        assert response.error_code == code
        assert (response.error_msg != '') == bool(rejected)

    def report(entries):
        for e in entries:
            probe.reports.publish(_entry_msg(e))
            if _entry_is_valid(e, FUZZ_NOW_S):
                if model.upsert(e[0], *e[1:5], e[6] * S + e[7]) == 'stale':
                    seen['topic_rejected'] += 1
            else:
                seen['topic_rejected'] += 1
        # A valid report after them: once it is in the set, they have all been handled.
        sentinel[0] += 1
        t = (FUZZ_BASE_S + 10) * S + sentinel[0]
        probe.reports.publish(_user('sentinel', 1.0, 2.0, 3.0, 0.5, t))
        model.upsert('sentinel', 1.0, 2.0, 3.0, 0.5, t)

    def remove(ids):
        response = probe.call(probe.remove, RemoveUsers.Request(ids=ids))
        live_before = set(model.live)
        removed, rejected, statuses, done = 0, [], set(), set()
        for uid in ids:
            if not _valid_id(uid):
                rejected.append(uid)
                statuses.add('invalid')
            elif uid in done:
                removed += 1
            elif uid in model.live:
                model.remove(uid, time.time_ns())
                done.add(uid)
                removed += 1
            else:
                rejected.append(uid)
                statuses.add('not_found')
        if probe.resent:
            # Sent twice: the second copy finds the ids the first removed "not registered".
            gone = [u for u in response.rejected_ids if u in live_before]
            assert response.removed + len(gone) == removed
            return
        assert response.removed == removed and list(response.rejected_ids) == rejected
        assert all(len(r) > 10 for r in response.rejection_reasons)
        code = (RemoveUsers.Response.ERROR_INVALID_INPUT if 'invalid' in statuses
                else RemoveUsers.Response.ERROR_NOT_FOUND if 'not_found' in statuses else 0)
        assert response.error_code == code

    # The examples share one registry and one model, so a failing one cannot be replayed
    # alone: no shrinking (the failure shows the op and the difference).
    @settings(max_examples=60, deadline=None, derandomize=True, database=None,
              phases=[Phase.generate], report_multiple_bugs=False,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(_ops)
    def run(op):
        kind, items = op
        {'register': register, 'report': report, 'remove': remove}[kind](items)
        seen[kind] += 1
        probe.wait_state(model.live, timeout_s=5.0)
        assert registry.alive()

    try:
        probe.wait_for_registry(registry.started_ns)
        probe.spin_until(lambda: probe.reports.get_subscription_count() > 0, 30.0,
                         'user_reports subscriber')
        # The cases named in the issue, once each, before the random ones.
        register([('n', math.nan, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('i', 0.0, math.inf, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('h', 1e308, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('', 0.0, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('x' * 10_000, 0.0, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('a', 1.0, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('dup', 1.0, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0),
                  ('dup', 2.0, 0.0, 0.0, 0.5, 'map', PAST_SECS[0], 0)])
        probe.wait_state(model.live)
        assert set(model.live) == {'a'}
        run()
        assert min(seen[k] for k in ('register', 'report', 'remove')) > 0, seen
        final = probe.call(probe.register, RegisterUsers.Request(
            users=[_user('after-fuzz', 1.0, 1.0, 0.0, 1.0, (FUZZ_BASE_S + 50) * S)]))
        assert final.accepted == 1
        assert registry.alive()
    finally:
        rc = registry.stop()
    log = registry.log()
    assert rc == 0, log[-2000:]
    topic_lines = [line for line in log.splitlines() if 'user_reports: rejected (' in line]
    assert len(topic_lines) == seen['topic_rejected'], (len(topic_lines), seen)
    assert all(line.split('): ', 1)[1].strip() for line in topic_lines)
    assert 'Traceback' not in log
    print(f'\n[fuzz] {seen}')


# -- dwell time -----------------------------------------------------------------------------

def _dwells(probe) -> dict:
    """Return {id: (dwell [s], version)} of the last users message."""
    return {u.id: (u.dwell_s, u.version)
            for u in deserialize_message(probe.raw, GroundUserArray).users}


def test_dwell_times_go_through_service_topics_and_restart_from_a_version_1_file(
        ros_env, tmp_path, probe):
    db = str(tmp_path / 'users.db')
    base = (time.time_ns() // S - 100_000) * S
    # A database written by the registry before dwell times existed.
    make_v1_database(db, [('old', 0, 1.0, 2.0, 0.0, 0.5, base, 2)])
    registry = Registry(ros_env, tmp_path / 'registry.log', db)
    try:
        probe.wait_for_registry(registry.started_ns)
        assert probe.state() == {'old': (1.0, 2.0, 0.0, 0.5, base, 2)}
        assert _dwells(probe) == {'old': (0.0, 2)}
        response = probe.call(probe.register, RegisterUsers.Request(users=[
            _user('hover', 10.0, 0.0, 0.0, 0.9, base + S, dwell_s=30.0),
            _user('neg', 0.0, 0.0, 0.0, 0.5, base + S, dwell_s=-1.0),
            _user('nan', 0.0, 0.0, 0.0, 0.5, base + S, dwell_s=math.nan),
            _user('quick', 5.0, 5.0, 0.0, 0.5, base + S),
            # Same report time, only the dwell time differs: a change, version 3.
            _user('old', 1.0, 2.0, 0.0, 0.5, base, dwell_s=12.5)]))
        assert list(response.accepted_ids) == ['hover', 'quick', 'old']
        assert list(response.versions) == [1, 1, 3] and response.accepted == 3
        assert list(response.rejected_ids) == ['neg', 'nan']
        assert 'user neg: dwell_s must be a finite number >= 0 s, got -1.0' in \
            response.rejection_reasons[0]
        assert 'user nan: dwell_s must be a finite number >= 0 s, got nan' in \
            response.rejection_reasons[1]
        assert response.error_code == RegisterUsers.Response.ERROR_INVALID_INPUT
        assert 'dwell_s' in response.error_msg
        # The accepted changes were published before the response was sent.
        probe.wait_state({'hover': (10.0, 0.0, 0.0, 0.9, base + S, 1),
                          'old': (1.0, 2.0, 0.0, 0.5, base, 3),
                          'quick': (5.0, 5.0, 0.0, 0.5, base + S, 1)}, timeout_s=5.0)
        assert _dwells(probe) == {'hover': (30.0, 1), 'old': (12.5, 3), 'quick': (0.0, 1)}
        # user_reports carries the dwell time too (one ordered stream: the bad report is
        # handled before the last one is in the set).
        probe.spin_until(lambda: probe.reports.get_subscription_count() > 0, 30.0,
                         'user_reports subscriber')
        probe.reports.publish(_user('streamed', 0.0, 0.0, 0.0, 0.5, base + 2 * S, dwell_s=0.5))
        probe.reports.publish(_user('bad-stream', 0.0, 0.0, 0.0, 0.5, base + 2 * S,
                                    dwell_s=-3.0))
        probe.reports.publish(_user('hover', 10.0, 0.0, 0.0, 0.9, base + 2 * S, dwell_s=45.0))
        expected = {'hover': (10.0, 0.0, 0.0, 0.9, base + 2 * S, 2),
                    'old': (1.0, 2.0, 0.0, 0.5, base, 3),
                    'quick': (5.0, 5.0, 0.0, 0.5, base + S, 1),
                    'streamed': (0.0, 0.0, 0.0, 0.5, base + 2 * S, 1)}
        probe.wait_state(expected)
        dwells = {'hover': (45.0, 2), 'old': (12.5, 3), 'quick': (0.0, 1), 'streamed': (0.5, 1)}
        assert _dwells(probe) == dwells
    finally:
        rc = registry.stop()
    log = registry.log()
    assert rc == 0, log[-2000:]
    assert 'user_reports: rejected (invalid): user bad-stream: dwell_s must be a finite ' \
        'number >= 0 s, got -3.0' in log
    # A restart reloads the dwell times from the (now version 2) file.
    again = Registry(ros_env, tmp_path / 'again.log', db)
    try:
        probe.wait_for_registry(again.started_ns)
        assert probe.state() == expected and _dwells(probe) == dwells
    finally:
        assert again.stop() == 0
    store = RegistryStore(db)
    assert {r.user_id: (r.user.dwell_s, r.version) for r in store.users()} == dwells
    store.close()


# -- rosbag ---------------------------------------------------------------------------------

def _bag_script(base):
    """Return the reports of the recorded session and the set they leave, built by hand."""
    msgs, expected = [], {}
    for i in range(30):
        msgs.append(_user(f'r{i:02d}', float(i), -float(i), 0.0, 0.1 + 0.03 * i, base + S))
        expected[f'r{i:02d}'] = (float(i), -float(i), 0.0, 0.1 + 0.03 * i, base + S, 1)
    for i in range(10):                          # newer: applied, version 2
        msgs.append(_user(f'r{i:02d}', 100.0 + i, -float(i), 0.0, 0.9, base + 2 * S))
        expected[f'r{i:02d}'] = (100.0 + i, -float(i), 0.0, 0.9, base + 2 * S, 2)
    msgs.append(_user('r10', 999.0, 0.0, 0.0, 0.5, base))            # older: ignored
    msgs.append(_user('r11', 11.0, -11.0, 0.0, 0.1 + 0.03 * 11, base + S))  # identical
    msgs.append(_user('bad-nan', math.nan, 0.0, 0.0, 0.5, base + S))
    msgs.append(_user('bad-frame', 0.0, 0.0, 0.0, 0.5, base + S, frame='odom'))
    msgs.append(_user('r12', 12.0, -12.0, 0.0, 0.0, base + 3 * S))    # w = 0: rejected
    msgs.append(_user('r13', -5.0, -13.0, 0.0, 0.49, base + S))       # same time, new data
    expected['r13'] = (-5.0, -13.0, 0.0, 0.49, base + S, 2)
    return msgs, expected


def test_a_recorded_bag_of_reports_replays_into_the_same_set(ros_env, tmp_path, probe):
    base = (time.time_ns() // S - 100_000) * S
    msgs, expected = _bag_script(base)
    live = Registry(ros_env, tmp_path / 'live.log')
    recorder = BagRecorder(probe.node, tmp_path / 'bag',
                           {'user_reports': (GroundUserMsg, REPORTS)})
    try:
        probe.wait_for_registry(live.started_ns)
        probe.spin_until(lambda: probe.reports.get_subscription_count() >= 2, 30.0,
                         'registry and recorder subscribed')
        for msg in msgs:
            probe.reports.publish(msg)
        probe.spin_until(lambda: recorder.counts['user_reports'] == len(msgs), 10.0,
                         f'{len(msgs)} reports recorded')
        live_state = probe.wait_state(expected)
    finally:
        recorder.close()
        assert live.stop() == 0
    # Only the recorder's subscription is left: the fresh registry's will be the second.
    probe.spin_until(lambda: probe.reports.get_subscription_count() == 1, 30.0,
                     'the stopped registry unsubscribed')
    with Reader(tmp_path / 'bag') as reader:
        (conn,) = reader.connections
        assert (conn.topic, conn.msgtype) == ('user_reports', 'uav_planner_msgs/msg/GroundUser')
        raws = [raw for _, _, raw in reader.messages()]
    assert len(raws) == len(msgs)
    fresh = Registry(ros_env, tmp_path / 'fresh.log')
    try:
        probe.wait_for_registry(fresh.started_ns)
        assert probe.state() == {}
        probe.spin_until(lambda: probe.reports.get_subscription_count() >= 2, 30.0,
                         'fresh registry subscribed')
        for raw in raws:
            probe.reports.publish(raw)
        assert probe.wait_state(expected) == live_state == expected
    finally:
        assert fresh.stop() == 0
    assert fresh.log().count('user_reports: rejected (') == 4


# -- parameters -----------------------------------------------------------------------------

def _map_msg(half_m):
    """Return an ObstacleMap with one 2 half_m x 2 half_m building centred on the origin."""
    msg = ObstacleMap(origin_latitude_deg=60.17, origin_longitude_deg=24.94, source='test')
    msg.header.frame_id = 'map'
    c = Cuboid(building_id='b')
    c.pose.position.z = 10.0
    c.pose.orientation.w = 1.0
    c.size.x = c.size.y = 2.0 * half_m
    c.size.z = 20.0
    msg.cuboids.append(c)
    return msg


def test_bad_parameters_are_refused_with_a_reason_and_the_old_values_stay(ros_env):
    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    with pytest.raises(InvalidInputError, match='x_min_m .* must be less than x_max_m'):
        UserRegistry(context=context, parameter_overrides=[
            Parameter('bounds.x_min_m', value=5.0), Parameter('bounds.x_max_m', value=1.0)])
    registry = UserRegistry(context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(registry)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    probe = Probe(0, context)
    stamp = [(time.time_ns() // S - 1000) * S]

    def accepted(x):
        stamp[0] += 1
        reply = probe.call(probe.register, RegisterUsers.Request(
            users=[_user('p', x, 0.0, 0.0, 0.5, stamp[0])]))
        assert reply.accepted or 'outside' in reply.rejection_reasons[0]
        return reply.accepted == 1

    def refused(name, value, reason):
        (result,) = registry.set_parameters([Parameter(name, value=value)])
        assert not result.successful and reason in result.reason, result.reason

    try:
        probe.wait_for_registry(0)
        refused('bounds.x_min_m', 2e6, 'out of range')
        refused('bounds.x_min_m', 20000.0, 'x_min_m (20000.0 m) must be less than x_max_m')
        refused('bounds.z_max_m', math.nan, 'out of range')
        refused('bounds.map_margin_m', -5.0, 'out of range')
        refused('max_future_s', -1.0, 'out of range')
        refused('max_future_s', 1e6, 'out of range')
        refused('bounds.from_map', 3, 'Wrong parameter type')
        refused('database_path', '/tmp/elsewhere.db', 'read-only')
        assert registry.get_parameter('bounds.x_min_m').value == -10000.0
        assert registry.get_parameter('database_path').value == ''
        assert accepted(9000.0)
        # A valid change applies to new reports ...
        (result,) = registry.set_parameters([Parameter('bounds.x_max_m', value=50.0)])
        assert result.successful
        assert not accepted(60.0) and accepted(40.0)
        # ... a refused one leaves it in effect.
        refused('bounds.x_max_m', -20000.0, 'must be less than x_max_m')
        assert registry.get_parameter('bounds.x_max_m').value == 50.0
        assert not accepted(60.0) and accepted(45.0)
        # Values are checked together: both ends move past the old x_max_m at once.
        result = registry.set_parameters_atomically([Parameter('bounds.x_min_m', value=100.0),
                                                     Parameter('bounds.x_max_m', value=200.0)])
        assert result.successful and not accepted(45.0) and accepted(150.0)
        # A map cuts the bounds to its extent plus bounds.map_margin_m (200 m by default).
        registry.set_parameters_atomically([Parameter('bounds.x_min_m', value=-10000.0),
                                            Parameter('bounds.x_max_m', value=10000.0)])
        latched = probe.node.create_publisher(ObstacleMap, 'obstacles', LATCHED)
        latched.publish(_map_msg(10.0))
        probe.spin_until(lambda: registry._store.bounds.x_max_m == 210.0, 10.0, 'map bounds')
        assert accepted(209.0) and not accepted(211.0)
        (result,) = registry.set_parameters([Parameter('bounds.from_map', value=False)])
        assert result.successful and accepted(211.0)
        # The project's client removes by id too.
        client = PlannerClient(context, 'registry_client')
        try:
            client.wait_for_services(names=['remove_users'])
            reply = client.remove(['p', 'p', 'ghost'])
        finally:
            client.destroy()
        assert reply.removed == 2 and list(reply.rejected_ids) == ['ghost']
        assert reply.error_code == RemoveUsers.Response.ERROR_NOT_FOUND
        assert registry.users() == []
        assert spinner.is_alive()
    finally:
        probe.close()
        executor.shutdown(timeout_sec=5.0)
        registry.destroy_node()
        rclpy.try_shutdown(context=context)
