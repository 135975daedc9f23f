"""
A UDP relay on loopback that loses, duplicates and delays datagrams, for tests and benchmarks.

It sits between a ground station and a vehicle that listens on ``127.0.0.1:vehicle_port``: the
ground station sends to the proxy's port instead (``udpout:127.0.0.1:<proxy.port>``), the
proxy forwards each datagram to the vehicle from a socket of its own and the vehicle's answers
back to the ground station that sent last. Each datagram, in either direction, is dropped with
probability ``loss``; else sent twice with probability ``duplicate``; and held back
``delay_s`` (so that later datagrams overtake it) with probability ``reorder``. The choices
come from a ``random.Random(seed)``.

Only 127.0.0.1 is used. The relay is bounded: it stops by itself after ``max_packets``
datagrams received or ``duration_s`` seconds, whichever comes first (or at :meth:`stop`).
"""

from dataclasses import dataclass
import heapq
import random
import select
import socket
import threading
import time
from typing import Optional

from ..core.validate import integer, real

_HOST = '127.0.0.1'
_MAX_DATAGRAM = 65535


@dataclass
class FaultTally:
    """What the proxy did: datagrams received per direction, and the faults applied."""

    to_vehicle: int = 0
    to_gcs: int = 0
    dropped: int = 0
    duplicated: int = 0
    delayed: int = 0
    forwarded: int = 0


class FaultProxy:
    """
    The relay (see the module docstring); use as a context manager or start()/stop().

    Parameters
    ----------
    vehicle_port
        The vehicle's UDP port on 127.0.0.1.
    loss, duplicate, reorder
        Probabilities in [0, 1) of dropping, duplicating and delaying a datagram.
    seed
        Seed of the fault choices.
    delay_s
        How long a delayed datagram is held [s], in [0, 1].
    max_packets
        Stop after this many datagrams received, >= 1.
    duration_s
        Stop after this many seconds [s], > 0.

    Raises
    ------
    InvalidInputError
        If a value is out of range.

    """

    def __init__(self, vehicle_port: int, loss: float = 0.2, duplicate: float = 0.02,
                 reorder: float = 0.05, seed: int = 0, delay_s: float = 0.03,
                 max_packets: int = 200000, duration_s: float = 300.0) -> None:
        self.vehicle_addr = (_HOST, integer(vehicle_port, 'vehicle_port', lo=1, hi=65535))
        self.loss, self.duplicate, self.reorder = (
            real(value, f'{name} (a probability)', lo=0.0, hi=1.0, hi_open=True)
            for name, value in (('loss', loss), ('duplicate', duplicate), ('reorder', reorder)))
        self.delay_s = real(delay_s, 'delay_s', lo=0.0, hi=1.0, unit='s')
        self.max_packets = integer(max_packets, 'max_packets', lo=1)
        self.duration_s = real(duration_s, 'duration_s', lo=0.0, hi=3600.0, lo_open=True,
                               unit='s')
        self.tally = FaultTally()
        self._random = random.Random(seed)
        self._gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._gcs_sock.bind((_HOST, 0))
        self._vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_sock.bind((_HOST, 0))
        self.port = self._gcs_sock.getsockname()[1]
        self._gcs_addr: Optional[tuple] = None
        self._queue = []  # heap of (send time, order, socket, data, address)
        self._order = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='fault-proxy', daemon=True)

    def start(self) -> 'FaultProxy':
        """Start relaying; return self."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop relaying (waits for the thread) and close the sockets."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        self._gcs_sock.close()
        self._vehicle_sock.close()

    def __enter__(self) -> 'FaultProxy':
        """Start the relay."""
        return self.start()

    def __exit__(self, *_exc) -> None:
        """Stop the relay."""
        self.stop()

    @property
    def running(self) -> bool:
        """Return True while the relay runs."""
        return self._thread.is_alive()

    def _schedule(self, data: bytes, sock, addr, now: float) -> None:
        """Apply the faults to one datagram: queue zero, one or two sends of it."""
        rnd = self._random
        if rnd.random() < self.loss:
            self.tally.dropped += 1
            return
        copies = 1
        if rnd.random() < self.duplicate:
            copies = 2
            self.tally.duplicated += 1
        when = now
        if rnd.random() < self.reorder:
            when += self.delay_s
            self.tally.delayed += 1
        for _ in range(copies):
            self._order += 1
            heapq.heappush(self._queue, (when, self._order, sock, data, addr))

    def _run(self) -> None:
        end = time.monotonic() + self.duration_s
        received = 0
        socks = [self._gcs_sock, self._vehicle_sock]
        while not self._stop.is_set() and received < self.max_packets:
            now = time.monotonic()
            if now >= end:
                break
            while self._queue and self._queue[0][0] <= now:
                _, _, sock, data, addr = heapq.heappop(self._queue)
                try:
                    sock.sendto(data, addr)
                    self.tally.forwarded += 1
                except OSError:
                    pass  # nobody listens there (yet): a loss like any other
            wake = min(end, self._queue[0][0] if self._queue else now + 0.1)
            try:
                ready, _, _ = select.select(socks, [], [], max(0.0, min(wake - now, 0.1)))
            except (OSError, ValueError):
                break
            now = time.monotonic()
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(_MAX_DATAGRAM)
                except OSError:
                    continue  # e.g. ICMP port unreachable reported on a UDP socket
                received += 1
                if sock is self._gcs_sock:
                    self._gcs_addr = addr
                    self.tally.to_vehicle += 1
                    self._schedule(data, self._vehicle_sock, self.vehicle_addr, now)
                elif self._gcs_addr is not None:
                    self.tally.to_gcs += 1
                    self._schedule(data, self._gcs_sock, self._gcs_addr, now)
        # Deliver what was let through before the end (held ones too, now).
        while self._queue and not self._stop.is_set():
            _, _, sock, data, addr = heapq.heappop(self._queue)
            try:
                sock.sendto(data, addr)
                self.tally.forwarded += 1
            except OSError:
                pass
