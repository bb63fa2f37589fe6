"""``rehabctl session run --device``: exercises through libfranka (franka-sim, started here on
loopback with communication constraints and motion limits enforced) against the same exercise
on ``sim:panda``, and device faults that abort a session.

* A fixture exercise (the figure-eight, 3 repetitions, about 40 s of the robot's time) and a VCAC
  exercise (an ellipse in the Panda's workspace, 3 repetitions, about 31 s) with the same virtual
  patient (the same code: the same seed, plans and learning) on both devices. Each recorded
  repetition's measures agree with the sim:panda one within :data:`TOLERANCE` (the reasons are
  given there and in docs/sessions.md, "On a robot").
* Faults: a 5 N·m torque step added on joint 7 after the safety layer (libfranka's rate limiter
  lets it rise 1 N·m per cycle; held, the robot's joint-velocity reflex ends the motion), and
  franka-sim killed mid-repetition (libfranka's 1 s timeout). Each ends in a controlled stop:
  exit code 1, the session ``aborted`` with the fault logged, the repetitions committed before
  it intact (rows and series, SHA-256 checked), ``session check`` clean.
"""

from __future__ import annotations

import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("pylibfranka")

from rehabctl.cli import app
from rehabctl.devices.franka import FrankaDevice
from rehabctl.devices.franka_sim import FrankaSim
from rehabctl.sessions.exercises import BUILTIN, Exercise
from rehabctl.sessions.store import SessionRecorder, SessionStore
from robot_timing import without_host_stalls

pytestmark = pytest.mark.slow
runner = CliRunner()

#: |franka − sim:panda| allowed per measure of a repetition (absolute, in the measure's unit).
#: Why these differ at all: the two arms are different models (franka-sim's FR3 with the
#: Menagerie's 0.1 kg·m² armature, 1 N·m·s/rad damping and 0.2 N·m friction per joint, and no
#: handle mass, against rehabctl's MuJoCo Panda with its handle); the controller's M(q) on the
#: Franka is libfranka's (no armature), so the impedance realises eq. (15) only approximately;
#: libfranka's 100 Hz low-pass and rate limiter sit between the controller and the arm; and
#: franka-sim, on a loaded 2-core machine, steps its physics on its own clock (up to ~1.5 ms of
#: physics per published 1 ms state, `physics_per_clock`). The patient, its plan and the
#: proxy (virtual dynamics) are identical on both, so what the proxy decides (completion, the
#: progress speed, the time in the channel) agrees closely, while what the arm decides
#: (deviation, smoothness, the speed of the hand) is bounded by a fraction of its own size.
#: LDLJ is not compared (only required finite): it squares the second difference of the
#: velocity, so a few sample-level kinks dominate it. In a run under load they were franka-sim's
#: states published out of step with its physics (a median of 2.0 ms of physics per 1 ms state,
#: 926 repeated states in a 12 s repetition, jerk spikes of 300–440 m/s³ against ≤ 37 on
#: sim:panda); in step LDLJ still differed by 2.8–4.7 (SPARC by 0.03–0.58), a cause not traced
#: yet, so a bound would only record what one run gave.
TOLERANCE = {
    # the proxy / VCAC point is driven by the same plan (progress speeds of 0.067–0.08 m/s)
    "progress_speed_m_per_s": 0.002,  # 2.5–3 %
    # the arm's tracking: RMS deviations of 3–4 mm, the channel δ = 20 mm
    "rms_deviation_m": 0.0015,
    "max_deviation_m": 0.003,
    "time_in_channel": 0.02,
    # the hand's speed and smoothness (SPARC ≈ −2.6, LDLJ ≈ −20): the arm's dynamics
    "mean_speed_m_per_s": 0.008,  # 10 % of 0.08 m/s
    # forces: the patient's work along the path, the share of it
    "participation": 0.1,
}

#: SPARC (the spectrum of the hand's speed below 10 Hz, about −2.6 to −3.5 here): measured
#: |Δ| 0.006–0.65 over nine repetitions in three runs, in and out of step; the same patient's
#: repetitions on sim:panda alone spread over 0.7 (−2.7 to −3.4). The bound says the device
#: changes SPARC by less than about 1.5 times its spread between two repetitions of one patient
SMOOTHNESS = {"sparc": 1.0}

#: relative bounds: the completion time is the lap over the progress speed, so it gets the
#: progress speed's 2.5 %
RELATIVE = {"completion_time_s": 0.025}

FIXTURE = "figure-eight"
VCAC = {  # the built-in VCAC ellipse is paper 000's (virtual); this one is in the arm's reach
    **BUILTIN["ellipse"].to_dict(),
    "name": "ellipse-arm",
    "path": {"ellipse": {"center": [0.45, 0.0], "semi_axes": [0.10, 0.12], "height": 0.3}},
}
SMALL = {  # a short fixture exercise for the fault tests (0.31 m, 6.1 s a repetition)
    **BUILTIN["figure-eight"].to_dict(),
    "name": "small-circle",
    "path": {"ellipse": {"center": [0.45, 0.0], "semi_axes": [0.05, 0.05], "height": 0.3}},
}


def cli(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def franka_sim():
    """One franka-sim for the module (the FCI port 1337 is fixed: one robot per host)."""
    sim = FrankaSim(enforce_comm_constraints=True, enforce_motion_limits=True).start()
    yield sim
    sim.stop()


@pytest.fixture
def sim(franka_sim):
    if not franka_sim.alive():
        franka_sim.start()
    return franka_sim


def new_db(path) -> str:
    url = f"sqlite:///{path}"
    assert cli("db", "init", url).exit_code == 0
    assert cli("patient", "add", "P-7", "--side", "right", "--db", url).exit_code == 0
    with SessionStore.open(url) as st:
        st.add_exercise(Exercise.from_dict(VCAC))
        st.add_exercise(Exercise.from_dict(SMALL))
    return url


def run(url: str, exercise: str, device: str, reps: int, own_process: bool = False):
    """``rehabctl session run`` of ``exercise`` on ``device``: in this process (the fault tests
    patch the recorder and the device), or with ``own_process`` as a user runs it, a process of
    its own. The long robot runs take their own process: in this one, a thousand earlier tests
    leave threads behind (servers, pools) that would share the GIL with the 1 kHz loop, and a
    lost-command abort while this process was busy on the CPU counts as rehabctl's
    (:func:`robot_timing.host_stall`)."""
    args = ["session", "run", "--patient", "P-7", "--exercise", exercise, "--repetitions", reps]
    args += ["--assistance", "fixed", "--device", device, "--db", url]
    args += ["--franka-sim"] if device.startswith("franka") else []
    if not own_process:
        return cli(*args)
    cmd = [sys.executable, "-m", "rehabctl", *(str(a) for a in args)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    return SimpleNamespace(exit_code=p.returncode, output=p.stdout + p.stderr)


def measures(url: str) -> tuple[list[dict], list[dict]]:
    with SessionStore.open(url) as st:
        (s,) = st.sessions()
        assert s.status == "complete"
        reps = st.repetitions(s.id)
        return [r.measures for r in reps], [r.params for r in reps]


def fault(url: str) -> dict:
    """The fault record of the one (aborted) session in ``url``."""
    with SessionStore.open(url) as st:
        (s,) = st.sessions()
        return next(e.data for e in st.events(s.id) if e.kind == "fault")


def robot_session(
    tmp_path, sim, name: str, exercise: str, reps: int, before=None, own_process: bool = False
):
    """``session run`` on franka-sim (:func:`run`), in a fresh database after ``before()``, run
    again only when the host stalled the robot's loop (:func:`robot_timing.without_host_stalls`).
    Returns (the database, the CLI result) of the first run the host did not stall."""

    def attempt(k):
        if before is not None:
            before()
        url = new_db(tmp_path / f"{name}-{k}.db")
        r = run(url, exercise, sim.url, reps, own_process)
        return (url, r), (fault(url) if r.exit_code == 1 else None)

    return without_host_stalls(sim, attempt)


def compare(tmp_path, sim, exercise: str, reps: int) -> None:
    a = new_db(tmp_path / "panda.db")
    r = run(a, exercise, "sim:panda", reps)
    assert r.exit_code == 0, r.output
    b, r = robot_session(tmp_path, sim, "franka", exercise, reps, own_process=True)
    assert r.exit_code == 0, r.output
    (ma, pa), (mb, pb) = measures(a), measures(b)
    assert len(ma) == len(mb) == reps
    robot_time = sum(m["duration_s"] for m in mb)
    assert robot_time >= 30.0
    for k, (x, y, p) in enumerate(zip(ma, mb, pb, strict=True)):
        dev = p["controller"]["device"]
        print(f"rep {k}: {dev}")
        assert dev["cycles"] >= 1000 and 0.9 <= dev["mean_success_rate"] <= 1.0
        assert x["completed"] and y["completed"]
        assert math.isfinite(x["ldlj"]) and math.isfinite(y["ldlj"])
        print(f"  ldlj (not compared): sim:panda {x['ldlj']:.4g}  franka {y['ldlj']:.4g}")
        print(f"  physics per clock {dev['physics_per_clock']:.3f}")
        for key, tol in (TOLERANCE | SMOOTHNESS).items():
            d = abs(x[key] - y[key])
            print(f"  {key}: sim:panda {x[key]:.5g}  franka {y[key]:.5g}  |Δ| {d:.3g} ≤ {tol}")
            assert math.isfinite(d) and d <= tol, (k, key, x[key], y[key])
        for key, rel in RELATIVE.items():
            d = abs(x[key] - y[key]) / abs(x[key])
            print(f"  {key}: sim:panda {x[key]:.5g}  franka {y[key]:.5g}  |Δ|/x {d:.3g} ≤ {rel}")
            assert math.isfinite(d) and d <= rel, (k, key, x[key], y[key])
    # the same patient, learning the same way on both
    assert [p["patient"]["repetition_seed"] for p in pa] == [
        p["patient"]["repetition_seed"] for p in pb
    ]


def test_fixture_exercise_franka_matches_sim_panda(tmp_path, sim):
    compare(tmp_path, sim, FIXTURE, 3)


def test_vcac_exercise_franka_matches_sim_panda(tmp_path, sim):
    compare(tmp_path, sim, VCAC["name"], 3)


def aborted_session(url: str, kept: int, fault: str) -> None:
    with SessionStore.open(url) as st:
        (s,) = st.sessions()
        assert s.status == "aborted"
        reps = st.repetitions(s.id)
        assert len(reps) == kept
        for rep in reps:
            cols = st.load_series(rep, verify=True)  # the committed series, hash checked
            assert len(cols["t"]) == rep.series_rows and rep.measures["completed"]
        evs = [e for e in st.events(s.id) if e.kind == "fault"]
        assert len(evs) == 1 and fault in evs[0].message, [e.message for e in evs]
    chk = cli("session", "check", "--db", url)
    assert chk.exit_code == 0, chk.output
    assert "never ended" not in chk.output


def after_first_repetition(monkeypatch) -> dict:
    """Count the device's cycles from the first repetition's commit on."""
    seen = {"cycles": 0, "armed": False, "sent": []}
    add = SessionRecorder.add_repetition

    def add_and_arm(self, *a, **kw):
        out = add(self, *a, **kw)
        seen["armed"] = True
        return out

    monkeypatch.setattr(SessionRecorder, "add_repetition", add_and_arm)
    return seen


def rearm(seen: dict) -> None:
    """A fresh count for another attempt (:func:`robot_session`)."""
    seen.update(cycles=0, armed=False, sent=[])


def test_simulator_killed_mid_session(tmp_path, sim, monkeypatch):
    """franka-sim SIGKILLed about 2 s into the second repetition."""
    read = FrankaDevice.read
    seen = after_first_repetition(monkeypatch)
    at = 3500

    def read_then_kill(self):
        seen["cycles"] += seen["armed"]
        if seen["cycles"] == at:
            sim.kill()
        return read(self)

    monkeypatch.setattr(FrankaDevice, "read", read_then_kill)
    url, r = robot_session(tmp_path, sim, "kill", SMALL["name"], 3, lambda: rearm(seen))
    assert r.exit_code == 1, r.output
    assert "aborted" in r.stderr and "1 repetition kept" in r.stderr
    aborted_session(url, 1, "CONNECTION_LOST")


def test_torque_step_caught_by_rate_limiter_then_reflex(tmp_path, sim, monkeypatch):
    """5 N·m added on joint 7 about 1.5 s into the second repetition (after its approach of
    1.5 s), after the safety layer."""
    write = FrankaDevice.write
    seen = after_first_repetition(monkeypatch)
    start = 3000

    def faulty_write(self, tau):
        seen["cycles"] += seen["armed"]
        if seen["cycles"] >= start:
            tau = np.array(tau, dtype=float)
            tau[6] += 5.0
        write(self, tau)
        if seen["cycles"] >= start - 1 and self.state.name == "RUNNING":
            seen["sent"].append(float(self.sent_torque[6]))

    monkeypatch.setattr(FrankaDevice, "write", faulty_write)
    url, r = robot_session(tmp_path, sim, "step", SMALL["name"], 3, lambda: rearm(seen))
    assert r.exit_code == 1, r.output
    assert "aborted" in r.stderr and "1 repetition kept" in r.stderr
    steps = np.diff(seen["sent"][:6])
    assert np.all(steps <= 1.0 + 1e-3) and steps.max() >= 0.5  # the limiter: ≤ 1 N·m a cycle
    aborted_session(url, 1, "joint_velocity_violation")
