"""The shared-memory layouts between the live loop's process and the UI process: the hand
set-point and heartbeat (:data:`SETPOINT`), the per-cycle record (:data:`RECORD`, one ring row
per cycle; :data:`RECORD_COLUMNS` names its Parquet columns) and the snapshot
(:func:`snapshot_layout`, 250 Hz, what the page shows)."""

from __future__ import annotations

from dataclasses import dataclass

from ..safety.layout import Layout as _Blocks

HIST_BINS = 5001  # |period error| in µs, 0 … 5000 (the last bin: ≥ 5 ms)
RING_ROWS = 16384  # 16 s of records at 1 kHz
HEARTBEAT_PERIOD = 0.02  # s, the UI's heartbeat


class Layout(_Blocks):
    """Named slices of a float64 vector: the safety filter's :class:`~rehabctl.safety.layout.Layout`
    (``slices``, ``size``) with the field names in order and ``layout[name]`` for a slice."""

    def __init__(self, fields: list[tuple[str, int]]) -> None:
        super().__init__(fields)
        self.names = [n for n, _ in fields]

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]


SETPOINT = Layout([("id", 1), ("t_sent", 1), ("x", 3), ("heartbeat", 1), ("connected", 1)])

RECORD = Layout(
    [
        ("t", 1),
        ("tick", 1),
        ("mode", 1),
        ("constraint", 1),
        ("hand", 1),
        ("gamma", 1),
        ("safety_mode", 1),
        ("setpoint", 3),
        ("hand_force", 3),
        ("x", 3),
        ("x_dot", 3),
        ("command", 3),
        ("command_velocity", 3),
        ("force_sensed", 3),
        ("force_guarded", 3),
        ("deviation", 1),
        ("force_normal", 1),
        ("force_tangential", 1),
        ("s", 1),
        ("s_dot", 1),
        ("period_error_ms", 1),
        ("busy_ms", 1),
        ("wake_late_ms", 1),
        ("cpu_ms", 1),
        ("faults", 1),
        ("switches", 1),
        ("run_delay_ms", 1),
        ("events", 1),
        ("setpoint_id", 1),
        ("wall", 1),
        ("f_el", 3),  # the fixture's band force F_el (exercise mode; the robot renders −F_el)
    ]
)

#: Parquet column names of a record row (vectors as name_1, name_2, name_3)
RECORD_COLUMNS = [
    n if RECORD[n].stop - RECORD[n].start == 1 else f"{n}_{i + 1}"
    for n in RECORD.names
    for i in range(RECORD[n].stop - RECORD[n].start)
]


def snapshot_layout(n_bodies: int) -> Layout:
    """The snapshot's fields for a robot of ``n_bodies`` displayed bodies (7 numbers each).

    Args:
        n_bodies: the number of displayed bodies.

    Returns:
        The snapshot's layout.
    """
    return Layout(
        [
            ("tick", 1),
            ("t_sim", 1),
            ("t_pub", 1),
            ("mode", 1),
            ("constraint", 1),
            ("hand", 1),
            ("safety_mode", 1),
            ("stop_reason", 1),
            ("user_stopped", 1),
            ("watchdog", 1),
            ("pending", 1),
            ("refusals", 1),
            ("gamma", 1),
            ("setpoint_id", 1),
            ("setpoint", 3),
            ("x", 3),
            ("command", 3),
            ("reference", 3),
            ("hand_force", 3),
            ("force_sensed", 3),
            ("metrics", 3),
            ("proxy", 2),
            ("events", 1),
            ("faults", 1),
            ("patient_done", 1),
            ("n_periods", 1),
            ("max_error", 1),
            ("missed", 1),
            ("busy_max", 1),
            ("heartbeat_age_max", 1),
            ("last_stop_cycles", 1),
            ("device_state", 1),  # rehabctl.devices.DeviceState
            ("aborted", 1),  # a device fault happened in this run (latched)
            ("poses", 7 * n_bodies),
        ]
    )


@dataclass(frozen=True)
class Names:
    """Shared-memory block names handed to the loop process."""

    snapshot: str
    setpoint: str
    ring: str
    hist: str
    n_bodies: int
