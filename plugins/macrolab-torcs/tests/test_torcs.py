"""TORCS in the loop: one scripted lap of E-Track 5, restarts, determinism, no leaks, the track.

Every test here runs a real TORCS 1.3.7 (seconds of it, not minutes); they skip when TORCS or
the robot is missing, and fail instead under MACROLAB_REQUIRE_TORCS=1 (CI).
"""

from __future__ import annotations

import os
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver
from macrolab.protocols import check_simulator
from macrolab.tracks import load_track
from macrolab.tracks.torcs_xml import read_torcs_xml

from macrolab_torcs.env import TorcsEnv, TorcsPhysicsWarning
from macrolab_torcs.leaks import torcs_pids, udp_port_open
from macrolab_torcs.process import (
    HOME_PREFIX,
    OWNER_FILE,
    TorcsError,
    TorcsProcess,
    parse_state,
    remove_stale_homes,
)

#: The scripted driver's lap of E-Track 5 on TORCS (skill 0.8, seeds 0-9): 46.26-47.43 s,
#: measured with benchmarks/bench_torcs.py --laps 10 (docs/torcs.md); the band adds 1 s.
LAP_BAND_S = (45.2, 48.5)


@pytest.fixture()
def env(torcs_installation):
    environment = TorcsEnv(track="e_track_5", laps=1, installation=torcs_installation)
    yield environment
    environment.close()


def test_scripted_driver_drives_one_lap(env):
    before = torcs_pids()
    observation, info = env.reset(seed=0)
    assert info["progress_m"] == pytest.approx(0.0, abs=0.05)  # the grid put at the line
    pid = env.torcs.pid
    driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(0))
    driver.reset(info)
    times = [info["time_s"]]
    for _ in range(5000):
        observation, _, terminated, truncated, info = env.step(driver.act())
        driver.observe(info)
        times.append(info["time_s"])
        if terminated or truncated:
            break
    assert info["status"] == "finished", info["status"]
    assert not info["off_track"]
    assert len(info["lap_times_s"]) == 1
    lap = info["lap_times_s"][0]
    assert LAP_BAND_S[0] <= lap <= LAP_BAND_S[1], lap
    assert info["section_time_s"] == pytest.approx(lap)
    # game time from TORCS: ticks of 20 or 22 ms, never a count of 20 ms ticks
    ticks = np.round(np.diff(times) * 1000).astype(int)
    assert set(ticks) <= {20, 22}, sorted(set(ticks))
    assert 20.0 < np.mean(np.diff(times)) * 1000 < 21.5

    # restart in the same process: back on the grid, clocks at zero
    _, info = env.reset(seed=1)
    assert env.torcs.pid == pid
    assert info["progress_m"] == pytest.approx(0.0, abs=0.05)
    assert info["time_s"] == 0.0 and info["lap_times_s"] == []

    # close: no torcs-bin of ours left, both UDP ports free
    client_port = env.torcs.sock.getsockname()[1]
    server_port = env.torcs.server[1]
    env.close()
    assert pid not in torcs_pids()
    assert torcs_pids() <= before
    assert not udp_port_open(client_port) and not udp_port_open(server_port)


def test_same_actions_same_result(torcs_installation):
    """Two runs of one macro sequence end at the same position: after an in-process restart,
    and in a fresh TORCS."""
    rng = np.random.default_rng(7)
    macros = [(rng.uniform(-0.3, 0.3), rng.uniform(0.3, 1.0), 0.0, int(rng.integers(5, 40)))]
    macros += [(0.05, 0.0, 0.6, 15), (0.0, 1.0, 0.0, 100)]

    def drive(environment: TorcsEnv) -> tuple[float, float, float]:
        _, info = environment.reset(seed=0)
        for steer, accel, brake, ticks in macros:
            for _ in range(ticks):
                _, _, terminated, truncated, info = environment.step([steer, accel, brake])
        return info["torcs_x"], info["torcs_y"], info["progress_m"]

    first = TorcsEnv(installation=torcs_installation)
    second = TorcsEnv(installation=torcs_installation)
    try:
        a, b = drive(first), drive(first)
        c = drive(second)
    finally:
        first.close()
        second.close()
    assert a == b == c
    assert a[2] > 20.0  # it went somewhere


def test_follows_the_simulator_protocol(env):
    check_simulator(env, steps=60)


def test_track_length_matches_the_importer(torcs_installation):
    xml = torcs_installation.track_xml("e-track-5")
    with TorcsProcess("e-track-5", installation=torcs_installation) as torcs:
        torcs.start()
        info = torcs.track_info()
    imported = read_torcs_xml(xml)
    assert info.length_m == pytest.approx(imported.length_m, abs=0.01)
    assert info.length_m == pytest.approx(load_track("e_track_5").length_m, abs=0.01)
    assert sum(s.length_m for s in info.segments) == pytest.approx(info.length_m, abs=0.01)
    assert info.width_m == pytest.approx(2 * imported.half_width_m)
    # per named piece of the XML: TORCS's sub-segments add up to the importer's segment
    by_name: dict[str, float] = {}
    for segment in info.segments:
        by_name[segment.name] = by_name.get(segment.name, 0.0) + segment.length_m
    for segment in imported.segments:
        if segment.name in by_name:
            assert by_name[segment.name] == pytest.approx(segment.length_m, abs=0.01), segment


def test_torcs_death_is_one_clear_error_and_reset_recovers(env):
    env.reset(seed=0)
    env.step([0.0, 1.0, 0.0])
    pid = env.torcs.pid
    os.kill(pid, signal.SIGKILL)
    with pytest.raises(TorcsError, match=r"TORCS exited \(code -9\) while it was asked to step"):
        for _ in range(10):
            env.step([0.0, 1.0, 0.0])
    assert env.torcs is None and pid not in torcs_pids()
    _, info = env.reset(seed=0)
    assert env.torcs.pid != pid
    _, _, _, _, info = env.step([0.0, 1.0, 0.0])
    assert info["speed_mps"] >= 0.0


def test_an_exception_in_the_loop_leaves_nothing(torcs_installation):
    environment = TorcsEnv(installation=torcs_installation)
    environment.reset(seed=0)
    pid = environment.torcs.pid
    with pytest.raises(Exception, match="action must be 3 finite numbers"):
        environment.step([float("nan"), 0.0, 0.0])
    # a bad action is refused before TORCS sees it; TORCS is still there for the next step
    assert environment.torcs.pid == pid
    environment.close()
    assert pid not in torcs_pids()


# Python's own Ctrl-C handler, as in a terminal: a suite started in the background (`cmd &`)
# hands its children SIGINT ignored
CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
from macrolab_torcs.env import TorcsEnv, TorcsPhysicsWarning
env = TorcsEnv()
env.reset(seed=0)
print(env.torcs.pid, flush=True)
while True:
    _, _, terminated, truncated, _ = env.step([0.0, 0.3, 0.0])
    if terminated or truncated:
        env.reset()
"""


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "sigkill"])
def test_no_torcs_left_when_python_is_interrupted_or_killed(torcs_installation, how):
    import subprocess
    import sys
    import time

    child = subprocess.Popen(
        [sys.executable, "-c", CHILD], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        pid = int(child.stdout.readline())
        assert pid in torcs_pids()
        time.sleep(0.3)  # well inside the lockstep loop
        child.send_signal(how)
        child.wait(timeout=20)
        deadline = time.monotonic() + 5
        while pid in torcs_pids() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pid not in torcs_pids()
    finally:
        child.kill()
        child.wait()
    # a SIGKILLed Python ran no finalizer: its TORCS home is removed at the next start
    homes = [p for p in Path(tempfile.gettempdir()).glob(HOME_PREFIX + "*")
             if (p / OWNER_FILE).is_file() and (p / OWNER_FILE).read_text().strip() == str(child.pid)]  # fmt: skip
    assert len(homes) == (1 if how == signal.SIGKILL else 0)  # Ctrl-C: removed on the way out
    remove_stale_homes()
    assert not any(home.exists() for home in homes)


def test_a_physics_divergence_truncates_the_episode_and_reset_recovers(env):
    """TORCS's simuv2 diverges to NaN for a car standing braked in gear for a while (its
    driven wheels oscillate through the differential): recorded in a training run on this
    machine (783 ticks of macros, the section 0-390 m) and replayed here."""
    actions = np.load(Path(__file__).parent / "data" / "physics_divergence_actions.npy")
    section = TorcsEnv(start_m=0.0, end_m=390.0, installation=env.installation)
    try:
        section.reset(seed=0)
        with pytest.warns(TorcsPhysicsWarning, match="non-finite state"):
            ticks = 0
            for action in actions:
                observation, reward, terminated, truncated, info = section.step(action)
                ticks += 1
                if terminated or truncated:
                    break
        assert ticks == len(actions)
        assert truncated and not terminated and info["torcs_physics_failure"]
        assert info["status"] == "timeout" and reward == 0.0
        assert np.all(np.isfinite(observation)) and section.physics_failures == 1
        observation, info = section.reset(seed=0)  # the restart reloads the car
        assert np.all(np.isfinite(observation)) and not info["torcs_physics_failure"]
    finally:
        section.close()


def test_an_scr_client_drives_it_as_the_scr_server(torcs_installation):
    """SCR compatibility: SCR(init ...) on the server port, ***identified***, the SCR sensor
    string (with range sensors), actions with their own gear, and (meta 1) to restart."""
    import socket

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    torcs = TorcsProcess("e-track-5", installation=torcs_installation)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(20)
    try:
        torcs.start(scr_port=port)
        angles = " ".join(str(a) for a in range(-90, 91, 10))
        client.settimeout(0.5)
        for _ in range(40):  # as snakeoil does: send init until TORCS is up and answers
            client.sendto(f"SCR(init {angles})".encode(), ("127.0.0.1", port))
            try:
                reply = client.recvfrom(65536)[0]
                break
            except TimeoutError:
                continue
        assert reply == b"***identified***"
        client.settimeout(20)
        message = client.recvfrom(65536)[0]
        state = parse_state(message)
        ranges = [float(v) for v in message.split(b"(track ")[1].split(b")")[0].split()]
        assert len(ranges) == 19 and 9.0 < ranges[0] < 11.0 and 9.0 < ranges[-1] < 11.0
        start = state["distRaced"]
        for _ in range(100):
            client.sendto(b"(accel 1)(brake 0)(gear 1)(steer 0)(clutch 0)(focus 0)(meta 0)",
                          ("127.0.0.1", port))  # fmt: skip
            state = parse_state(client.recvfrom(65536)[0])
        assert state["gear"] == 1 and state["distRaced"] > start + 5.0  # its gear, not ours
        client.sendto(b"(meta 1)", ("127.0.0.1", port))
        restarted = parse_state(client.recvfrom(65536)[0])
        assert restarted["distRaced"] == pytest.approx(start, abs=0.01)
    finally:
        client.close()
        torcs.close()


def test_the_main_jobs_default_section_is_the_paper_section(torcs_installation):
    env = TorcsEnv(section="default", end_m=None, installation=torcs_installation)
    assert (env.start_m, env.section_length_m) == (0.0, 390.0)
    env.close()


def test_the_binary_wire_drives_as_the_scr_strings_do(torcs_installation):
    """The same actions on both wires: the same states (to the text's 9 digits), every field
    in its place; the binary one is the default."""

    def drive(binary: bool) -> list[dict[str, float]]:
        with TorcsProcess("e-track-5", installation=torcs_installation, binary=binary) as torcs:
            states = [torcs.start()]
            assert torcs.binary is binary
            for tick in range(150):
                states.append(torcs.step(0.2 if tick > 100 else 0.0, 1.0, 0.0))
            states.append(torcs.restart())
        return states

    binary, text = drive(True), drive(False)
    assert TorcsProcess("e-track-5", installation=torcs_installation).binary
    for a, b in zip(binary, text, strict=True):
        for name in ("time", "distFromStart", "toMiddle", "yawError", "vx", "yawRate", "x"):
            assert a[name] == pytest.approx(b[name], rel=1e-6, abs=1e-4), name
        assert a["gear"] == b["gear"] and a["laps"] == b["laps"]


def test_the_fast_action_path_is_the_checked_one(env):
    from macrolab.simulators import common

    space = env.action_space
    for action in ([0.1, 0.5, 0.0], (2.0, -1.0, 3.0), np.array([-0.3, 1.0, 0.2], np.float32)):
        checked = np.clip(common.checked_movement(action), space.low, space.high)
        assert common.held_movement(action, space) == tuple(float(m) for m in checked)
    with pytest.raises(Exception, match="3 finite numbers"):
        common.held_movement([0.0, float("nan"), 0.0], space)
