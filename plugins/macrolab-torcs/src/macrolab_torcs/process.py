"""One TORCS process driven in lockstep over UDP by the macrolab_scr robot.

:class:`TorcsProcess` writes a results-only race (``torcs-bin -r race.xml``) into a private
temporary folder (its own TORCS home, so nothing touches ``~/.torcs``), starts ``torcs-bin``
itself under ``stdbuf -oL`` (the ``torcs`` wrapper does not exec, so its PID would not be the
simulator's), and talks to the robot on a UDP port of its own: the client binds a free port and
gives it to the robot, which binds a free port of its own and sends its first state there.

Nothing is left behind: :meth:`TorcsProcess.close` (also run by a finalizer, at interpreter exit
and on every error) kills the process group and removes the folder, and the robot asks the
kernel to kill TORCS when the process that started it dies (``PR_SET_PDEATHSIG``), so even a
``SIGKILL`` of Python leaves no simulator running.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import tempfile
import time
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from macrolab.errors import MacrolabError
from macrolab.files import process_alive

from macrolab_torcs.installation import ROBOT_NAME, Installation, find_installation

#: How long TORCS may take to load the track and send its first state (s).
STARTUP_TIMEOUT_S = 30.0
#: How long one decision tick or restart may take before TORCS counts as hung (s).
STEP_TIMEOUT_S = 10.0
#: The robot exits when its client has been silent this long (s): a safety net only.
ROBOT_TIMEOUT_S = 600.0

#: How often a client waiting for TORCS checks that TORCS is still alive (s).
POLL_S = 0.5

#: A scalar field of a state, ``(name number)``; list fields (values with spaces) never match.
_FIELD = re.compile(rb"\((\w+) ([-+\d.eEnaif]+)\)")

#: macrolab's binary wire (the robot's ``state_binary``, ``MACROLAB_TORCS_BINARY=1``): a state
#: is ``MLS1``, the field count (uint32) and these fields as little-endian doubles; an action
#: is ``MLA1``, 4 pad bytes, steer, accel, brake. It skips formatting ~70 fields as text in the
#: robot and parsing them with a regex here (docs/torcs.md, "Throughput").
#: The state's time, pose and motion, first on the wire: what the env reads every tick (a state
#: without one of them, or with one not finite, is an error there).
STATE_FIELDS = (
    "time",
    "distFromStart",
    "toMiddle",
    "yawError",
    "vx",
    "vy",
    "yawRate",
    "wheelAngle",
    "width",
    "x",
    "y",
)
BIN_FIELDS = STATE_FIELDS + (
    "laps",
    "lastLapTime",
    "gear",
    "yaw",
    "curLapTime",
    "distRaced",
    "rpm",
    "steerLock",
    "segment",
)
BIN_STATE_MAGIC = b"MLS1"
#: ``text`` makes TorcsProcess (and so the env) speak SCR strings instead (debugging, peers).
WIRE_ENV = "MACROLAB_TORCS_WIRE"
_BIN_STATE = struct.Struct(f"<4sI{len(BIN_FIELDS)}d")
_BIN_ACTION = struct.Struct("<4s4x3d")
_SEGMENT = re.compile(rb"\(seg (\d+) (\w+) (\S+) (\S+) (\S+) (\S+) (\S+) ([^()]*)\)")


class TorcsError(MacrolabError):
    """TORCS died, hung or refused to start: one line, with the last line of its log."""


def parse_state(message: bytes) -> dict[str, float]:
    """A state as ``{field: value}``: binary (:data:`BIN_FIELDS`) or an SCR string (scalar
    fields only; lists are skipped)."""
    if message[:4] == BIN_STATE_MAGIC:
        return parse_binary_state(message)
    return {name.decode(): float(value) for name, value in _FIELD.findall(message)}


def parse_binary_state(message: bytes) -> dict[str, float]:
    """A binary state (:data:`BIN_FIELDS`); a robot of another version is one clear error."""
    if len(message) != _BIN_STATE.size:
        raise TorcsError(
            f"the robot sent a binary state of {len(message)} bytes, this client reads "
            f"{_BIN_STATE.size}: the installed robot is another version (run macrolab-torcs setup)"
        )
    _, count, *values = _BIN_STATE.unpack(message)
    if count != len(BIN_FIELDS):
        raise TorcsError(
            f"the robot sends {count} binary fields, this client reads {len(BIN_FIELDS)}: "
            "the installed robot is another version (run macrolab-torcs setup)"
        )
    return dict(zip(BIN_FIELDS, values, strict=True))


def binary_action(steer: float, accel: float, brake: float) -> bytes:
    """The binary action for one tick (the robot shifts itself)."""
    return _BIN_ACTION.pack(b"MLA1", steer, accel, brake)


def action_text(steer: float, accel: float, brake: float) -> bytes:
    """The SCR action string for one tick, without a gear (the robot shifts itself)."""
    return b"(accel %.6f)(brake %.6f)(steer %.6f)" % (accel, brake, steer)


@dataclass(frozen=True)
class TrackSegment:
    """One segment of TORCS's own track model (TORCS splits turns into short pieces)."""

    id: int
    type: str  # "str", "lft" or "rgt"
    start_m: float
    length_m: float
    radius_m: float
    arc_rad: float
    width_m: float
    name: str


@dataclass(frozen=True)
class TrackInfo:
    """TORCS's track: its length, width and segment list, as the engine loaded them."""

    length_m: float
    width_m: float
    segments: tuple[TrackSegment, ...]


def race_xml(*, track: str, category: str, distance_to_start_m: float, laps: int = 10000) -> str:
    """A results-only practice race of one macrolab_scr car, listed twice.

    Two identical races let the robot restart in-process: it resets the engine's race counter
    to 1 and ends the race, so the engine runs race 2 again instead of ending the event. No
    damage (a training car must not be retired mid-run) and no corner-cutting penalty.
    """
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params SYSTEM "params.dtd">
<params name="macrolab" type="param" mode="mw">
  <section name="Header">
    <attstr name="name" val="macrolab"/>
    <attstr name="description" val="macrolab-torcs lockstep race"/>
    <attnum name="priority" val="100"/>
  </section>
  <section name="Tracks">
    <attnum name="maximum number" val="1"/>
    <section name="1">
      <attstr name="name" val={quoteattr(track)}/>
      <attstr name="category" val={quoteattr(category)}/>
    </section>
  </section>
  <section name="Races">
    <section name="1"><attstr name="name" val="Practice"/></section>
    <section name="2"><attstr name="name" val="Practice"/></section>
  </section>
  <section name="Practice">
    <attnum name="laps" val="{int(laps)}"/>
    <attstr name="type" val="practice"/>
    <attstr name="starting order" val="drivers list"/>
    <attstr name="restart" val="yes"/>
    <attstr name="display mode" val="results only"/>
    <attstr name="display results" val="no"/>
    <attnum name="damage factor" val="0.0"/>
    <attstr name="corner cutting time penalty" val="no"/>
    <section name="Starting Grid">
      <attnum name="rows" val="1"/>
      <attnum name="distance to start" val="{float(distance_to_start_m):.6f}"/>
      <attnum name="initial speed" unit="km/h" val="0"/>
    </section>
  </section>
  <section name="Drivers">
    <attnum name="maximum number" val="1"/>
    <section name="1">
      <attnum name="idx" val="0"/>
      <attstr name="module" val="{ROBOT_NAME}"/>
    </section>
  </section>
</params>
"""


def robot_xml(car: str) -> str:
    """The robot's driver file, read from the private TORCS home before the installed one."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params SYSTEM "../../libs/tgf/params.dtd">
<params name="{ROBOT_NAME}" type="robotdef">
  <section name="Robots">
    <section name="index">
      <section name="0">
        <attstr name="name" val="{ROBOT_NAME}"/>
        <attstr name="team" val="macrolab"/>
        <attstr name="car name" val={quoteattr(car)}/>
        <attnum name="race number" val="1"/>
      </section>
    </section>
  </section>
</params>
"""


#: TORCS's private homes are temporary folders named so, each with the owner's PID in it.
HOME_PREFIX = "macrolab-torcs-"
OWNER_FILE = "owner.pid"


def remove_stale_homes() -> list[Path]:
    """Remove the private TORCS homes whose owning Python process is gone.

    A Python process killed by SIGKILL runs no finalizer: its TORCS dies with it
    (``PR_SET_PDEATHSIG``) but its folder stays; the next start cleans it. Folders of live
    processes, of other users, or without an owner file are left alone.
    """
    removed = []
    for folder in Path(tempfile.gettempdir()).glob(HOME_PREFIX + "*"):
        try:
            owner = int((folder / OWNER_FILE).read_text().strip())
        except (OSError, ValueError):
            continue
        if owner != os.getpid() and not process_alive(owner):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _kill_group(process: subprocess.Popen, folder: str | None) -> None:
    """Kill TORCS (and stdbuf, had it not exec'd yet), reap it, remove its folder."""
    if process.poll() is None:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            process.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):  # else the kernel reaps it
            process.wait(timeout=5)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


class TorcsProcess:
    """A running ``torcs-bin`` with the macrolab_scr robot: send actions, receive states.

    Args:
        track: TORCS track name (``e-track-5``).
        category: its category folder (``oval``); found from the data folder when ``None``.
        distance_to_start_m: the starting grid's distance to the start line: the car starts
            at ``track length - distance_to_start_m`` along the track.
        car: TORCS car name (``car1-trb1``).
        installation: the TORCS folders (found when ``None``).
        binary: use macrolab's binary wire for states and actions (faster than SCR strings:
            docs/torcs.md); ``False``: SCR strings (the benchmarks' plain SCR loop); ``None``:
            binary unless the environment variable ``MACROLAB_TORCS_WIRE`` is ``text``.
    """

    def __init__(
        self,
        track: str = "e-track-5",
        category: str | None = None,
        *,
        distance_to_start_m: float = 0.0,
        car: str = "car1-trb1",
        installation: Installation | None = None,
        binary: bool | None = None,
    ) -> None:
        self.installation = installation or find_installation()
        if binary is None:
            binary = os.environ.get(WIRE_ENV, "binary").strip().lower() != "text"
        self.binary = bool(binary)
        self.track = track
        self.category = category or self.installation.tracks().get(track)
        self.installation.track_xml(track, self.category)  # a clear error if it is not there
        self.installation.car_xml(car)
        self.car = car
        self.distance_to_start_m = float(distance_to_start_m)
        self.process: subprocess.Popen | None = None
        self.folder: str | None = None
        self.sock: socket.socket | None = None
        self.server: tuple[str, int] | None = None
        self.last_message = b""
        self.restarts = 0
        self._finalizer: weakref.finalize | None = None

    # -- life cycle ----------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    @property
    def pid(self) -> int | None:
        return None if self.process is None else self.process.pid

    def start(self, *, scr_port: int | None = None) -> dict[str, float]:
        """Start TORCS; returns the first state of the race (the car on the grid).

        With ``scr_port`` TORCS is an SCR server for another client instead (snakeoil,
        gym_torcs): it waits on that UDP port for ``SCR(init ...)``; returns ``{}``.
        """
        self.close()
        remove_stale_homes()
        folder = tempfile.mkdtemp(prefix=HOME_PREFIX)
        self.folder = folder
        (Path(folder) / OWNER_FILE).write_text(f"{os.getpid()}\n")
        try:
            home = Path(folder)
            local = home / "local"
            (local / "config").mkdir(parents=True)
            (local / "drivers" / ROBOT_NAME).mkdir(parents=True)
            shutil.copy(
                self.installation.data_dir / "config" / "raceengine.xml",
                local / "config" / "raceengine.xml",
            )
            (local / "drivers" / ROBOT_NAME / f"{ROBOT_NAME}.xml").write_text(robot_xml(self.car))
            race = home / "race.xml"
            race.write_text(
                race_xml(
                    track=self.track,
                    category=str(self.category),
                    distance_to_start_m=self.distance_to_start_m,
                )
            )
            env = dict(os.environ)
            env.update(
                HOME=str(home),
                LD_LIBRARY_PATH=os.pathsep.join(
                    p
                    for p in (str(self.installation.shared_lib_dir), env.get("LD_LIBRARY_PATH"))
                    if p
                ),
                MACROLAB_TORCS_PARENT_PID=str(os.getpid()),
                MACROLAB_TORCS_TIMEOUT_S=str(ROBOT_TIMEOUT_S),
            )
            if scr_port is None:
                self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self.sock.bind(("127.0.0.1", 0))
                env["MACROLAB_TORCS_CLIENT_PORT"] = str(self.sock.getsockname()[1])
                env["MACROLAB_TORCS_BINARY"] = "1" if self.binary else "0"
            else:  # an SCR server: any SCR client connects to this port with SCR(init ...)
                env.pop("MACROLAB_TORCS_CLIENT_PORT", None)
                env["MACROLAB_TORCS_PORT"] = str(int(scr_port))
            self.log_path = home / "torcs.log"
            with open(self.log_path, "wb") as log:
                self.process = subprocess.Popen(
                    [
                        "stdbuf",
                        "-oL",
                        str(self.installation.binary),
                        "-l",
                        str(local),
                        "-L",
                        str(self.installation.lib_dir),
                        "-D",
                        str(self.installation.data_dir),
                        "-r",
                        str(race),
                    ],
                    cwd=self.installation.data_dir,
                    env=env,
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,  # its own group: killed as a whole, not by our Ctrl-C
                )
            self._finalizer = weakref.finalize(self, _kill_group, self.process, folder)
            self._finalizer.atexit = True
            if scr_port is not None:
                return {}
            message, self.server = self._receive_from(STARTUP_TIMEOUT_S, "start")
            self.sock.connect(self.server)  # send() and recv() without addresses from now on
            self.sock.settimeout(POLL_S)
            if self.binary and message[:4] != BIN_STATE_MAGIC:
                self.binary = False  # a robot built before the binary wire: SCR strings
            return parse_state(message)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """End TORCS (kill it: lockstep has nothing to flush), free the port, remove the folder."""
        if self._finalizer is not None:
            self._finalizer()  # kills the group and removes the folder, once
            self._finalizer = None
        elif self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
        self.folder = None
        if self.sock is not None:
            self.sock.close()
            self.sock = None
        self.server = None

    # -- lockstep ------------------------------------------------------------------------

    def _receive_from(self, timeout_s: float, doing: str) -> tuple[bytes, tuple[str, int]]:
        """The robot's first datagram and its address (its port is the kernel's choice)."""
        assert self.sock is not None
        deadline = time.monotonic() + timeout_s
        while True:
            self.sock.settimeout(min(POLL_S, max(deadline - time.monotonic(), 1e-3)))
            try:
                message, address = self.sock.recvfrom(65536)
            except TimeoutError:
                self._check_alive(deadline, timeout_s, doing)
                continue
            if message.startswith(b"***"):
                if message.startswith(b"***shutdown***"):
                    raise self._died(doing)
                continue  # ***identified*** and other SCR notices
            self.last_message = message
            return message, address

    def _receive(self, timeout_s: float, doing: str) -> bytes:
        """The robot's next message (the socket is connected to it, with a POLL_S timeout).

        The fast path is one ``recv``; only a wait longer than POLL_S looks at the clock and
        at TORCS's process.
        """
        sock = self.sock
        assert sock is not None
        deadline = None
        while True:
            try:
                message = sock.recv(65536)
            except TimeoutError:
                if deadline is None:
                    deadline = time.monotonic() + timeout_s - POLL_S
                self._check_alive(deadline, timeout_s, doing)
                continue
            if message[:3] == b"***":
                if message.startswith(b"***shutdown***"):
                    raise self._died(doing)
                continue
            self.last_message = message
            return message

    def _check_alive(self, deadline: float, timeout_s: float, doing: str) -> None:
        if not self.running:
            raise self._died(doing) from None
        if time.monotonic() >= deadline:
            error = TorcsError(
                f"TORCS did not answer within {timeout_s:g} s ({doing}); "
                f"stopped it (log: {self._log_tail()})"
            )
            self.close()
            raise error from None

    def _died(self, doing: str) -> TorcsError:
        code = None if self.process is None else self.process.wait(timeout=5)
        error = TorcsError(
            f"TORCS exited (code {code}) while it was asked to {doing}: {self._log_tail()}"
        )
        self.close()
        return error

    def _log_tail(self) -> str:
        try:
            lines = [
                line.strip()
                for line in Path(self.log_path).read_text(errors="replace").splitlines()
                if line.strip()
            ]
        except OSError:
            return "no log"
        return lines[-1][:200] if lines else "empty log"

    def _exchange(self, message: bytes, doing: str) -> bytes:
        if self.sock is None or self.server is None:
            raise TorcsError(f"TORCS is not running (cannot {doing}); reset the env to start it")
        try:
            self.sock.send(message)
            return self._receive(STEP_TIMEOUT_S, doing)
        except ConnectionRefusedError:  # the connected socket heard that the robot's port closed
            raise self._died(doing) from None

    def step(self, steer: float, accel: float, brake: float) -> dict[str, float]:
        """Hold the action for one decision tick; returns the state after it."""
        if self.binary:
            return parse_state(self._exchange(binary_action(steer, accel, brake), "step"))
        return parse_state(self._exchange(action_text(steer, accel, brake), "step"))

    def step_raw(self, message: bytes) -> bytes:
        """Send any SCR message and return the robot's raw reply (benchmarks, SCR clients)."""
        return self._exchange(message, "step")

    def restart(self) -> dict[str, float]:
        """Restart the race in-process; returns the first state of the new race."""
        state = parse_state(self._exchange(b"(restart)", "restart"))
        self.restarts += 1
        return state

    def track_info(self) -> TrackInfo:
        """TORCS's own track length, width and segment list (asked between two ticks)."""
        segments: list[TrackSegment] = []
        start = 0
        header: Mapping[str, float] = {}
        while start >= 0:
            reply = self._exchange(b"(track %d)" % start, "describe its track")
            header = parse_state(reply)
            for match in _SEGMENT.findall(reply):
                sid, kind, lg, length, radius, arc, width, name = match
                segments.append(
                    TrackSegment(
                        int(sid),
                        kind.decode(),
                        float(lg),
                        float(length),
                        float(radius),
                        float(arc),
                        float(width),
                        name.decode(),
                    )
                )
            start = int(header.get("next", -1))
        return TrackInfo(float(header["trackLength"]), float(header["trackWidth"]), tuple(segments))

    def __enter__(self) -> TorcsProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
