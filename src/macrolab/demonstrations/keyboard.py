"""A person drives: keyboard (arrows or WASD) or gamepad, in a pygame window, every tick logged.

Mapped as racing games do, so a digital keyboard still gives analogue-feeling inputs:

- steering moves towards full lock while a key is held (``steer_rate_per_s``) and eases back to
  centre when it is released (``centre_rate_per_s``); at speed the reachable lock shrinks
  (``speed_sensitivity``), as in most racing games;
- the pedals rise while held (``pedal_rise_per_s``) and fall when released
  (``pedal_fall_per_s``), so a tap is a partial press;
- a gamepad's left stick steers (dead zone and expo), its triggers are the pedals; keyboard and
  pad work together.

Keys: Left/Right or A/D steer, Up/W accelerator, Down/S brake, R restarts the race (it is not
saved), Esc or closing the window quits; races already finished are kept. The window shows the
track around the car, a map, the lap timer (current, last, best), the speed and the inputs on the
paper's device scale.

:class:`RecordSession` runs the races; :func:`ControlState.update` is the input model.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab.demonstrations.recording import RaceLog, RecordingWrapper
from macrolab.units import TICK_S, normalised_to_device


@dataclass
class ControlFeel:
    """How keys become analogue inputs (per-second rates in normalised units)."""

    steer_rate_per_s: float = 3.0
    centre_rate_per_s: float = 5.0
    speed_sensitivity: float = 2.0
    pedal_rise_per_s: float = 4.0
    pedal_fall_per_s: float = 8.0
    stick_dead_zone: float = 0.08
    stick_expo: float = 0.5


@dataclass
class ControlState:
    """The wheel and pedals as the person currently holds them (normalised units)."""

    steer: float = 0.0
    accel: float = 0.0
    brake: float = 0.0

    def update(
        self,
        feel: ControlFeel,
        *,
        left: bool,
        right: bool,
        up: bool,
        down: bool,
        speed_mps: float = 0.0,
        dt_s: float = TICK_S,
        stick: float | None = None,
        accel_trigger: float | None = None,
        brake_trigger: float | None = None,
    ) -> tuple[float, float, float]:
        """Advance one tick from the keys (and pad, if any); returns ``(steer, accel, brake)``."""
        lock = 1.0 / (1.0 + feel.speed_sensitivity * (speed_mps / 30.0) ** 2)
        direction = (1 if left else 0) - (1 if right else 0)
        if stick is not None and abs(stick) > feel.stick_dead_zone:
            magnitude = (abs(stick) - feel.stick_dead_zone) / (1 - feel.stick_dead_zone)
            magnitude = (1 - feel.stick_expo) * magnitude + feel.stick_expo * magnitude**3
            self.steer = math.copysign(magnitude, stick) * lock
        elif direction:
            target = direction * lock
            rate = feel.steer_rate_per_s if self.steer * direction >= 0 else feel.centre_rate_per_s
            self.steer = _towards(self.steer, target, rate * dt_s)
        else:
            self.steer = _towards(self.steer, 0.0, feel.centre_rate_per_s * dt_s)
        self.accel = _pedal(self.accel, up, accel_trigger, feel, dt_s)
        self.brake = _pedal(self.brake, down, brake_trigger, feel, dt_s)
        return self.steer, self.accel, self.brake


def _towards(value: float, target: float, step: float) -> float:
    if value < target:
        return min(target, value + step)
    return max(target, value - step)


def _pedal(
    value: float, pressed: bool, trigger: float | None, feel: ControlFeel, dt_s: float
) -> float:
    if trigger is not None and trigger > 0.02:
        return float(min(1.0, trigger))
    if pressed:
        return min(1.0, value + feel.pedal_rise_per_s * dt_s)
    return max(0.0, value - feel.pedal_fall_per_s * dt_s)


@dataclass
class GamepadAxes:
    """Which gamepad axes are which (SDL numbering; XInput pads: triggers 4 and 5, rest -1)."""

    steer_axis: int = 0
    accel_axis: int = 5
    brake_axis: int = 4
    trigger_rest: float = -1.0


@dataclass
class _HUD:
    race: int = 0
    races: int = 1
    laps: int = 1
    lap_start_s: float = 0.0
    last_lap_s: float | None = None
    best_lap_s: float | None = None
    message: str = ""
    trail: list[tuple[float, float]] = field(default_factory=list)


class RecordSession:
    """Drive ``races`` races in a pygame window; every finished race goes to ``on_race``.

    A race that ends off the track, or is restarted with R, is not kept and is driven again.
    Quitting (Esc, window close) ends the session and keeps the races already finished.
    ``realtime=False`` runs frames as fast as they are asked for (tests, posted events).
    """

    KEYS_LEFT = ("K_LEFT", "K_a")
    KEYS_RIGHT = ("K_RIGHT", "K_d")
    KEYS_UP = ("K_UP", "K_w")
    KEYS_DOWN = ("K_DOWN", "K_s")

    def __init__(
        self,
        env: gym.Env,
        *,
        races: int,
        laps: int | None = None,
        seed: int = 0,
        feel: ControlFeel | None = None,
        axes: GamepadAxes | None = None,
        window_px: tuple[int, int] = (1100, 720),
        pixels_per_m: float = 4.0,
        realtime: bool = True,
        wait_for_input: bool = True,
        on_race: Callable[[list[RaceLog]], None] | None = None,
    ) -> None:
        import pygame

        from macrolab.simulators.base import LappingSimulator, track_of  # the env's: imported

        self.pygame = pygame
        self.recorder = env if isinstance(env, RecordingWrapper) else RecordingWrapper(env)
        self.races = races
        base = env.unwrapped
        self.laps = laps or (int(base.laps) if isinstance(base, LappingSimulator) else 1)
        self.seed = seed
        self.feel = feel or ControlFeel()
        self.axes = axes or GamepadAxes()
        self.realtime = realtime
        self.wait_for_input = wait_for_input
        self.on_race = on_race
        self.pixels_per_m = pixels_per_m
        self.finished: list[RaceLog] = []
        self.quit = False
        self.control = ControlState()
        self._held: set[int] = set()
        self._keys = {
            name: {getattr(pygame, key) for key in keys}
            for name, keys in (
                ("left", self.KEYS_LEFT),
                ("right", self.KEYS_RIGHT),
                ("up", self.KEYS_UP),
                ("down", self.KEYS_DOWN),
            )
        }
        pygame.display.init()
        pygame.font.init()
        pygame.joystick.init()
        self.screen = pygame.display.set_mode(window_px)
        pygame.display.set_caption(
            "macrolab-record: drive with arrows/WASD or a gamepad; Esc quits"
        )
        self.font = pygame.font.Font(None, 26)
        self.big_font = pygame.font.Font(None, 44)
        self.clock = pygame.time.Clock()
        self.joystick = None
        if pygame.joystick.get_count() > 0:
            self.joystick = pygame.joystick.Joystick(0)
            self.joystick.init()
        self.track = track_of(env)
        self._map_cache: Any = None
        self.hud = _HUD(races=races, laps=self.laps)
        self._started = False
        self._info: dict[str, Any] = {}
        self._attempt = 0
        self._start_race()

    # -- race flow ----------------------------------------------------------------------
    def _start_race(self) -> None:
        race = len(self.finished)
        _, self._info = self.recorder.reset(seed=self.seed + 1000 * race + self._attempt)
        self.control = ControlState()
        self.hud.race = race
        self.hud.lap_start_s = 0.0
        self.hud.trail = []
        self._started = not self.wait_for_input
        self._ticks = 0
        self._laps_count = 0

    def run(self) -> list[RaceLog]:
        """Frames until every race is driven or the person quits; the finished races."""
        while self.frame():
            pass
        self.close()
        return self.finished

    def close(self) -> None:
        self.pygame.display.quit()

    def frame(self) -> bool:
        """Handle input, advance one tick, draw; False once the session is over."""
        pg = self.pygame
        restart = False
        for event in pg.event.get():
            if event.type == pg.QUIT or (event.type == pg.KEYDOWN and event.key == pg.K_ESCAPE):
                self.quit = True
            elif event.type == pg.KEYDOWN:
                self._held.add(event.key)
                if event.key == pg.K_r:
                    restart = True
            elif event.type == pg.KEYUP:
                self._held.discard(event.key)
            elif event.type == pg.JOYDEVICEADDED and self.joystick is None:
                self.joystick = pg.joystick.Joystick(event.device_index)
                self.joystick.init()
        if self.quit:
            self.recorder.discard_current()
            return False
        if restart:
            self.recorder.discard_current()
            self._attempt += 1
            self.hud.message = "restarted (that attempt is not kept)"
            self._start_race()
        pressed = {name: bool(self._held & keys) for name, keys in self._keys.items()}
        stick, accel_trigger, brake_trigger = self._pad()
        if not self._started:
            if pressed["up"] or pressed["left"] or pressed["right"] or (accel_trigger or 0) > 0.05:
                self._started = True
                self.hud.message = ""
            else:
                self._draw(waiting=True)
                self._tick_clock()
                return True
        action = self.control.update(
            self.feel,
            speed_mps=float(self._info.get("speed_mps", 0.0)),
            stick=stick,
            accel_trigger=accel_trigger,
            brake_trigger=brake_trigger,
            **pressed,
        )
        _, _, terminated, truncated, self._info = self.recorder.step(np.asarray(action, np.float32))
        self._ticks += 1
        self._track_laps()
        if "x" in self._info:
            self.hud.trail.append((float(self._info["x"]), float(self._info["y"])))
        if terminated or truncated:
            race = self.recorder.races[-1]
            if race.finished and not race.off_track:
                self.finished.append(race)
                self.hud.message = f"race {len(self.finished)} saved ({race.duration_s:.2f} s)"
                if self.on_race is not None:
                    self.on_race(list(self.finished))
                if len(self.finished) >= self.races:
                    self._draw()
                    return False
            else:
                self.recorder.races.pop()
                self._attempt += 1
                self.hud.message = "off the track: that race is not kept, drive it again"
            self._start_race()
        self._draw()
        self._tick_clock()
        return True

    def _track_laps(self) -> None:
        laps = self._info.get("lap_times_s") or []
        if len(laps) > self._laps_count:
            self.hud.last_lap_s = float(laps[-1])
            best = min(float(t) for t in laps)
            self.hud.best_lap_s = (
                best if self.hud.best_lap_s is None else min(best, self.hud.best_lap_s)
            )
            self.hud.lap_start_s = self._ticks * TICK_S
        self._laps_count = len(laps)

    def _pad(self) -> tuple[float | None, float | None, float | None]:
        if self.joystick is None:
            return None, None, None
        js = self.joystick
        axes = js.get_numaxes()

        def axis(i: int) -> float | None:
            return float(js.get_axis(i)) if 0 <= i < axes else None

        stick = axis(self.axes.steer_axis)
        rest = self.axes.trigger_rest

        def trigger(i: int) -> float | None:
            value = axis(i)
            if value is None:
                return None
            return max(0.0, (value - rest) / (1.0 - rest)) if rest < 1.0 else value

        return (
            (-stick if stick is not None else None),
            trigger(self.axes.accel_axis),
            trigger(self.axes.brake_axis),
        )

    def _tick_clock(self) -> None:
        if self.realtime:
            self.clock.tick(round(1.0 / TICK_S))

    # -- drawing --------------------------------------------------------------------------
    def _draw(self, waiting: bool = False) -> None:
        pg = self.pygame
        screen = self.screen
        width, height = screen.get_size()
        screen.fill((40, 110, 50))
        cx, cy = float(self._info.get("x", 0.0)), float(self._info.get("y", 0.0))
        scale = self.pixels_per_m

        def to_screen(points: np.ndarray) -> list[tuple[float, float]]:
            sx = width / 2 + (points[:, 0] - cx) * scale
            sy = height / 2 - (points[:, 1] - cy) * scale
            return list(zip(sx.tolist(), sy.tolist(), strict=True))

        if self.track is not None:
            if self._map_cache is None:
                centre = self.track.sample(4.0)[:, :2]
                left, right = self.track.edges(4.0)
                self._map_cache = (centre, left, right)
            centre, left, right = self._map_cache
            # the asphalt as one quad per piece between the edges, only those in view
            reach = (width + height) / scale
            near = np.flatnonzero(np.hypot(centre[:-1, 0] - cx, centre[:-1, 1] - cy) < reach)
            left_px, right_px = to_screen(left), to_screen(right)
            for i in near:
                pg.draw.polygon(
                    screen,
                    (90, 90, 95),
                    (left_px[i], left_px[i + 1], right_px[i + 1], right_px[i]),
                )
            pg.draw.lines(screen, (235, 235, 235), True, to_screen(left), 2)
            pg.draw.lines(screen, (235, 235, 235), True, to_screen(right), 2)
            start = np.array(
                [
                    self.track.pose_at(0.0, lat)[:2]
                    for lat in (-self.track.half_width_m, self.track.half_width_m)
                ]
            )
            pg.draw.line(screen, (250, 250, 250), *to_screen(start), 4)
        if len(self.hud.trail) > 1:
            pg.draw.lines(
                screen, (250, 200, 60), False, to_screen(np.array(self.hud.trail[-600:])), 1
            )
        heading = float(self._info.get("heading_rad", 0.0))
        car = np.array([[2.3, 0], [-2.0, 1.0], [-2.0, -1.0]])
        rotation = np.array(
            [[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]]
        )
        car = car @ rotation.T + [cx, cy]
        pg.draw.polygon(screen, (220, 40, 40), to_screen(car))
        self._draw_minimap(cx, cy)
        self._draw_hud(waiting)
        pg.display.flip()

    def _draw_minimap(self, cx: float, cy: float) -> None:
        if self._map_cache is None:
            return
        pg = self.pygame
        centre = self._map_cache[0]
        lo, hi = centre.min(axis=0), centre.max(axis=0)
        box = 200
        s = box / max(hi - lo)
        w, h = self.screen.get_size()

        def mini(p: np.ndarray) -> list[tuple[float, float]]:
            return [(w - box - 15 + (x - lo[0]) * s, 15 + box - (y - lo[1]) * s) for x, y in p]

        pg.draw.lines(self.screen, (200, 200, 200), True, mini(centre), 2)
        ((mx, my),) = mini(np.array([[cx, cy]]))
        pg.draw.circle(self.screen, (220, 40, 40), (int(mx), int(my)), 4)

    def _draw_hud(self, waiting: bool) -> None:
        pg = self.pygame
        info = self._info
        now = self._ticks * TICK_S
        lap = min(len(info.get("lap_times_s") or []) + 1, self.laps)
        speed_kmh = 3.6 * float(info.get("speed_mps", 0.0))
        lines = [
            f"race {self.hud.race + 1}/{self.hud.races}   lap {lap}/{self.laps}",
            f"lap time {now - self.hud.lap_start_s:6.2f} s   race {now:6.2f} s",
            "last "
            + (f"{self.hud.last_lap_s:.2f} s" if self.hud.last_lap_s else "-")
            + "   best "
            + (f"{self.hud.best_lap_s:.2f} s" if self.hud.best_lap_s else "-"),
        ]
        for i, text in enumerate(lines):
            self.screen.blit(self.font.render(text, True, (255, 255, 255)), (15, 15 + 26 * i))
        self.screen.blit(
            self.big_font.render(f"{speed_kmh:5.0f} km/h", True, (255, 255, 80)), (15, 100)
        )
        wheel, pedal_a, pedal_b = normalised_to_device(
            self.control.steer, self.control.accel, self.control.brake
        )
        w, h = self.screen.get_size()
        self.screen.blit(
            self.font.render(
                f"wheel {wheel:4.1f}  accel {pedal_a:5.1f}  brake {pedal_b:5.1f}",
                True,
                (255, 255, 255),
            ),
            (15, h - 60),
        )
        bar = pg.Rect(15, h - 30, 200, 12)
        pg.draw.rect(self.screen, (80, 80, 80), bar)
        pg.draw.rect(self.screen, (120, 180, 255), (115 - 100 * self.control.steer, h - 30, 4, 12))
        pg.draw.rect(self.screen, (60, 200, 60), (230, h - 30, 100 * self.control.accel, 12))
        pg.draw.rect(self.screen, (220, 60, 60), (340, h - 30, 100 * self.control.brake, 12))
        message = "press Up / W (or the accelerator) to start" if waiting else self.hud.message
        if message:
            text = self.big_font.render(message, True, (255, 255, 255))
            self.screen.blit(text, (w / 2 - text.get_width() / 2, 60))


def has_display() -> bool:
    """Whether a window can open (a display, or SDL's dummy driver for headless tests)."""
    if os.environ.get("SDL_VIDEODRIVER") == "dummy" or not sys.platform.startswith("linux"):
        return True  # Windows and macOS always have their window system
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
