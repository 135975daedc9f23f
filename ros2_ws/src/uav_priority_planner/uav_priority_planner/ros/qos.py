"""QoS profiles of the project's topics, decided once here (documented in the README)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Latched state (obstacles, users, plan, path): reliable, transient local, depth 1, so a
#: late subscriber receives the last message.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Event streams (user_reports): reliable, volatile, the last 100 kept for slow readers.
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)

#: Reports on user_reports that DDS keeps for the registry until it takes them [-].
REPORT_QUEUE_DEPTH = 1000

#: user_reports as the registry subscribes to it: EVENTS with REPORT_QUEUE_DEPTH, so that a
#: burst of that many reports arriving while the registry is busy (e.g. publishing a large
#: set) is kept. Depth does not affect compatibility: any reliable publisher matches; one that
#: sends bursts should use this depth too (its unacknowledged reports are kept).
REPORTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=REPORT_QUEUE_DEPTH,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)

#: /diagnostics: reliable, volatile, keep last 10 (as diagnostic_updater publishes it).
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

#: vehicle_pose: reliable, volatile, the last 1000 poses kept for slow readers. A SITL at
#: speed-up 10 sends 100 poses per second of wall time; a recorder that fell behind by more
#: than the 100 of EVENTS lost some (3028 of 3288 in one run), so the bridge publishes and
#: a recorder subscribes with this depth.
TRACK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
