"""Registry ``demonstrator``: who drives the demonstration.

Every demonstrator has one method::

    demonstrate(make_env, *, seed, previous=(), on_race=None, progress=True) -> DemoSet | Primitives

``make_env(laps)`` builds the configured simulator set to drive ``laps`` whole laps from the
start line per episode (one episode = one race); ``laps=None`` keeps the simulator's own
episode (e.g. its section). ``previous`` are races already recorded (resuming an
interrupted collection: only the missing races are driven); ``on_race(races)`` is called with
every race so far each time one finishes, so the caller can save as it goes. A demonstrator that
reads existing data returns a :class:`DemoSet` (tick logs) or, for a primitive CSV, the
:class:`~macrolab.primitives.Primitives` directly.

Built-ins: ``scripted`` (the human-like driver of :mod:`.scripted`), ``keyboard`` (a person, in
a pygame window, :mod:`.keyboard`), ``file`` (a demo file or a primitive CSV) and ``telemetry``
(someone else's telemetry CSV, :mod:`.telemetry`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from macrolab.demonstrations.demofile import FORMAT, DemoSet, load_demo
from macrolab.demonstrations.keyboard import ControlFeel, GamepadAxes
from macrolab.demonstrations.recording import RaceLog, RecordingWrapper
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver
from macrolab.errors import ConfigError, DataFileError, MacrolabError
from macrolab.primitives import Primitives
from macrolab.registry import register

MakeEnv = Callable[[int], gym.Env]
OnRace = Callable[[list[RaceLog]], None]
T = TypeVar("T")


def _check_laps(value: Any) -> int | None:
    return None if value is None else _check_count("laps", value)


def _check_count(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"demonstrator.{name} must be a whole number >= {minimum}, got {value!r}")
    return value


#: The driver's defaults (:class:`DriverProfile`'s fields), which the signature below names.
_PROFILE = DriverProfile()
#: An attempt's time limit on a simulator that is no DrivingEnv (which has its own limit), s.
FALLBACK_RACE_S = 600.0
#: The keyboard's defaults: how keys become analogue inputs, and the gamepad's axes.
_FEEL, _GAMEPAD = ControlFeel(), GamepadAxes()


def _built(cls: type[T], value: T | Mapping[str, Any] | None) -> T:
    """A copy of ``value`` if it is a ``cls`` already (a signature's default), else one made
    from its mapping (a TypeError names an unknown key)."""
    return replace(value) if isinstance(value, cls) else cls(**dict(value or {}))


def race_seed(seed: int, race: int, attempt: int = 0) -> int:
    """The seed of one race (and retry), derived from the demonstration's seed."""
    return int(np.random.SeedSequence([seed, race, attempt]).generate_state(1)[0])


@register("demonstrator", "scripted")
class ScriptedDemonstrator:
    """A scripted human-like driver: reaction delay, noisy quantised held inputs, skill.

    Defaults: the paper's 10 races of 2 laps, and the driver's are
    :class:`~macrolab.demonstrations.scripted.DriverProfile`'s (one source; the config schema
    ``schema/demonstrator/scripted`` is this signature). An attempt that leaves
    the track, or does not finish in ``max_race_s`` (``None``: the simulator's own episode
    limit, its ``max_time_s``, which grows with the laps' length; else 600 s), is discarded and
    the race driven again:
    :attr:`discarded` and :attr:`off_track` count them (in the demo's metadata as
    ``discarded_attempts`` / ``off_track_attempts`` / ``attempts``)."""

    def __init__(
        self,
        races: int = 10,
        laps: int | None = 2,
        max_attempts: int = 5,
        max_race_s: float | None = None,
        skill: float = _PROFILE.skill,
        reaction_ms: float | None = _PROFILE.reaction_ms,
        hold_median_ms: float | None = _PROFILE.hold_median_ms,
        hold_min_ms: float = _PROFILE.hold_min_ms,
        hold_max_ms: float = _PROFILE.hold_max_ms,
        steer_noise: float | None = _PROFILE.steer_noise,
        pedal_noise: float | None = _PROFILE.pedal_noise,
        speed_noise_mps: float | None = _PROFILE.speed_noise_mps,
        steer_step: float = _PROFILE.steer_step,
        pedal_step: float = _PROFILE.pedal_step,
        corner_grip: float | None = _PROFILE.corner_grip,
        brake_grip: float | None = _PROFILE.brake_grip,
        line_width: float | None = _PROFILE.line_width,
        limit_grip: float | None = _PROFILE.limit_grip,
        limit_brake: float | None = _PROFILE.limit_brake,
        edge_margin_m: float = _PROFILE.edge_margin_m,
        lookahead_s: float = _PROFILE.lookahead_s,
    ) -> None:
        self.races = _check_count("races", races)
        self.laps = _check_laps(laps)
        self.max_attempts = _check_count("max_attempts", max_attempts)
        if max_race_s is not None and (
            isinstance(max_race_s, bool)
            or not isinstance(max_race_s, int | float)
            or max_race_s <= 0
        ):
            raise ConfigError(
                f"demonstrator.max_race_s must be null or a number > 0, got {max_race_s!r}"
            )
        self.max_race_s = None if max_race_s is None else float(max_race_s)
        self.profile = DriverProfile(
            skill=skill,
            reaction_ms=reaction_ms,
            hold_median_ms=hold_median_ms,
            hold_min_ms=hold_min_ms,
            hold_max_ms=hold_max_ms,
            steer_noise=steer_noise,
            pedal_noise=pedal_noise,
            speed_noise_mps=speed_noise_mps,
            steer_step=steer_step,
            pedal_step=pedal_step,
            corner_grip=corner_grip,
            brake_grip=brake_grip,
            line_width=line_width,
            limit_grip=limit_grip,
            limit_brake=limit_brake,
            edge_margin_m=edge_margin_m,
            lookahead_s=lookahead_s,
        )
        self.discarded = 0
        self.off_track = 0
        self.attempts = 0

    def attempt_counts(self) -> dict[str, int]:
        """Attempts driven by the last :meth:`demonstrate` call, and how many were discarded."""
        return {
            "attempts": self.attempts,
            "discarded_attempts": self.discarded,
            "off_track_attempts": self.off_track,
        }

    def demonstrate(
        self,
        make_env: MakeEnv,
        *,
        seed: int,
        previous: Sequence[RaceLog] = (),
        on_race: OnRace | None = None,
        progress: bool = True,
    ) -> DemoSet:
        from macrolab.simulators.common import wrapper_attr  # the simulator package, when used

        env = RecordingWrapper(make_env(self.laps))
        if wrapper_attr(env, "track") is None:  # through gymnasium's wrapper access
            env.close()
            raise MacrolabError(
                "the scripted demonstrator needs a simulator that exposes its track "
                "(env.unwrapped.track), as track_driving and pymunk do; this one does not "
                "(use demonstrator=keyboard or demonstrator=file)"
            )
        races = list(previous)[: self.races]
        # attempts of this call (the caller adds those of resumed races: collect.py)
        self.discarded = self.off_track = self.attempts = 0
        bar = tqdm(
            total=self.races,
            initial=len(races),
            desc="scripted races",
            unit="race",
            disable=None if progress else True,  # None: none off a terminal
        )
        try:
            while len(races) < self.races:
                races.append(self._drive_race(env, seed, len(races)))
                bar.update(1)
                bar.set_postfix(lap_s=" ".join(f"{t:.1f}" for t in races[-1].lap_times_s))
                if on_race is not None:
                    on_race(list(races))
        finally:
            bar.close()
            env.close()
        return DemoSet(races, dict(self.attempt_counts()))

    def race_limit_s(self, env: gym.Env) -> float:
        """How long an attempt may take: ``max_race_s``, else the simulator's episode limit."""
        from macrolab.simulators.base import DrivingEnv

        if self.max_race_s is not None:
            return self.max_race_s
        if isinstance(env.unwrapped, DrivingEnv):
            return float(env.unwrapped.max_time_s)
        return FALLBACK_RACE_S

    def _drive_race(self, env: RecordingWrapper, seed: int, race: int) -> RaceLog:
        for attempt in range(self.max_attempts):
            self.attempts += 1
            rng = np.random.default_rng(race_seed(seed, race, attempt))
            driver = ScriptedDriver(env, self.profile, rng)
            _, info = env.reset(seed=race_seed(seed, race, attempt) % (2**31))
            driver.reset(info)
            for _ in range(int(self.race_limit_s(env) * 1000 / env.dt_ms)):
                _, _, terminated, truncated, info = env.step(driver.act())
                driver.observe(info)
                if terminated or truncated:
                    break
            else:
                env.discard_current()
                self.discarded += 1
                continue
            log = env.races.pop()
            if log.finished and not log.off_track:
                return log
            self.discarded += 1
            self.off_track += int(log.off_track)
        raise MacrolabError(
            f"the scripted driver did not finish race {race} in {self.max_attempts} attempts "
            f"(off the track or too slow); lower demonstrator.skill or check the simulator"
        )


@register("demonstrator", "keyboard")
class KeyboardDemonstrator:
    """A person drives in a pygame window: arrows/WASD or a gamepad (see ``macrolab-record``)."""

    def __init__(
        self,
        races: int = 10,
        laps: int | None = 2,
        realtime: bool = True,
        wait_for_input: bool = True,
        window_px: Sequence[int] = (1100, 720),
        pixels_per_m: float = 4.0,
        feel: ControlFeel | Mapping[str, float] | None = _FEEL,
        gamepad: GamepadAxes | Mapping[str, float] | None = _GAMEPAD,
    ) -> None:
        self.races = _check_count("races", races)
        self.laps = _check_laps(laps)
        self.realtime = bool(realtime)
        self.wait_for_input = bool(wait_for_input)
        self.window_px = (int(window_px[0]), int(window_px[1]))
        self.pixels_per_m = float(pixels_per_m)
        try:
            self.feel = _built(ControlFeel, feel)
            self.axes = _built(GamepadAxes, gamepad)
        except TypeError as error:
            raise ConfigError(f"demonstrator.keyboard: {error}") from None

    def demonstrate(
        self,
        make_env: MakeEnv,
        *,
        seed: int,
        previous: Sequence[RaceLog] = (),
        on_race: OnRace | None = None,
        progress: bool = True,
    ) -> DemoSet:
        from macrolab.demonstrations.keyboard import RecordSession, has_display

        if not has_display():
            raise MacrolabError(
                "demonstrator=keyboard needs a display for its window (no DISPLAY is set); "
                "use demonstrator=scripted for headless runs"
            )
        kept = list(previous)[: self.races]

        def saved(races: list[RaceLog]) -> None:
            if on_race is not None:
                on_race(kept + races)

        session = RecordSession(
            make_env(self.laps),
            races=self.races - len(kept),
            laps=self.laps,
            seed=seed + len(kept),
            feel=self.feel,
            axes=self.axes,
            window_px=self.window_px,
            pixels_per_m=self.pixels_per_m,
            realtime=self.realtime,
            wait_for_input=self.wait_for_input,
            on_race=saved,
        )
        races = session.run() if self.races > len(kept) else []
        return DemoSet(kept + races, {"quit_early": session.quit})


@register("demonstrator", "file")
class FileDemonstrator:
    """An existing demonstration: a demo file (tick logs) or a primitive-action CSV."""

    def __init__(self, path: str) -> None:
        if not isinstance(path, str) or not path or path == "???":
            raise ConfigError("demonstrator.path: give the demo file or primitive CSV to load")
        self.path = Path(path).expanduser()

    def demonstrate(self, make_env: MakeEnv | None = None, **_: Any) -> DemoSet | Primitives:
        if not self.path.is_file():
            raise DataFileError(self.path, "no such demo file or primitive CSV")
        with self.path.open("rb") as handle:
            head = handle.read(64)
        if head[:2] == b"\x1f\x8b" or head.lstrip(b"\xef\xbb\xbf").startswith(
            f"# {FORMAT} ".encode()
        ):
            return load_demo(self.path)
        from macrolab.primitive_csv import read_primitive_csv

        return read_primitive_csv(self.path)


@register("demonstrator", "telemetry")
class TelemetryDemonstrator:
    """Someone else's telemetry CSV (time, steer, throttle, brake), mapped and resampled."""

    def __init__(self, path: str, mapping: Mapping[str, Any]) -> None:
        from macrolab.demonstrations.telemetry import TelemetryMapping

        if not isinstance(path, str) or not path or path == "???":
            raise ConfigError("demonstrator.path: give the telemetry CSV to import")
        self.path = Path(path).expanduser()
        self.mapping = TelemetryMapping(mapping)

    def demonstrate(self, make_env: MakeEnv | None = None, **_: Any) -> DemoSet:
        from macrolab.demonstrations.telemetry import import_telemetry

        return import_telemetry(self.path, self.mapping)
