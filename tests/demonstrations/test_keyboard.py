"""A person at the keyboard, headless: SDL's dummy video driver and posted key events."""

from __future__ import annotations

import numpy as np
import pygame
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab import registry
from macrolab.demonstrations.collect import collect_demonstrations
from macrolab.demonstrations.demofile import load_demo
from macrolab.demonstrations.keyboard import ControlFeel, ControlState, RecordSession

# a short course on the first straight (s1 is 100 m): a race takes a few seconds of driving
SECTION = {"start_m": 0.0, "end_m": 60.0}


def _press(key: int) -> None:
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode="", scancode=0))


def _release(key: int) -> None:
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=key, mod=0, unicode="", scancode=0))


def test_steering_eases_back_to_centre_and_pedals_feel_analogue():
    feel = ControlFeel()
    state = ControlState()
    for _ in range(5):  # 100 ms of Left
        state.update(feel, left=True, right=False, up=True, down=False)
    assert 0.25 < state.steer < 0.35  # 3 per second
    assert state.accel == pytest.approx(0.4)  # 4 per second: a short tap is a partial press
    for _ in range(4):  # released: back towards centre at 5 per second
        state.update(feel, left=False, right=False, up=False, down=False)
    assert state.steer == pytest.approx(0.3 - 0.4, abs=0.11) or state.steer == 0.0
    assert state.steer >= 0.0 and state.accel == pytest.approx(0.0, abs=1e-9)
    # at speed the reachable lock is smaller
    fast = ControlState()
    for _ in range(100):
        fast.update(feel, left=True, right=False, up=False, down=False, speed_mps=40.0)
    assert fast.steer == pytest.approx(1.0 / (1.0 + feel.speed_sensitivity * (40.0 / 30.0) ** 2))
    assert fast.steer < 0.3


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans(), st.floats(0, 80)),
        max_size=60,
    )
)
def test_controls_always_stay_in_range(presses):
    feel, state = ControlFeel(), ControlState()
    for left, right, up, down, speed in presses:
        steer, accel, brake = state.update(
            feel, left=left, right=right, up=up, down=down, speed_mps=speed
        )
        assert -1.0 <= steer <= 1.0 and 0.0 <= accel <= 1.0 and 0.0 <= brake <= 1.0


def test_a_finished_race_is_saved_and_quitting_mid_race_keeps_it(track_driving_cfg):
    env = registry.build("simulator", {**track_driving_cfg, **SECTION})
    saved: list[int] = []
    session = RecordSession(
        env, races=3, realtime=False, on_race=lambda races: saved.append(len(races))
    )
    try:
        for _ in range(20):  # waiting for the first press: nothing is recorded
            assert session.frame()
        assert len(session.recorder.current_log()) == 0
        _press(pygame.K_UP)
        _press(pygame.K_a)
        for _ in range(15):
            session.frame()
        _release(pygame.K_a)
        frames = 0
        while not saved and frames < 2000:
            assert session.frame()
            frames += 1
        assert saved == [1]
        race = session.finished[0]
        assert race.finished and len(race) > 100
        assert race.movements[:, 1].max() == pytest.approx(1.0)  # the accelerator was floored
        assert race.movements[:15, 0].max() > 0.3  # Left (A) steered left for a moment...
        assert race.movements[40:, 0].max() < 1e-6  # ...and the wheel came back to centre
        for _ in range(30):  # race 2 under way, then the person quits
            session.frame()
        assert len(session.recorder.current_log()) > 0
        pygame.event.post(pygame.event.Event(pygame.QUIT))
        assert session.frame() is False
        assert session.quit and len(session.finished) == 1
    finally:
        session.close()


def test_keyboard_demonstrator_saves_each_race_through_collect(tmp_path, track_driving_cfg):
    pygame.display.init()
    _press(pygame.K_w)
    collected = collect_demonstrations(
        {**track_driving_cfg, **SECTION},
        {"name": "keyboard", "races": 2, "laps": None, "realtime": False},
        None,
        seed=0,
        out_dir=tmp_path,
        progress=False,
    )
    assert len(collected.demo.races) == 2
    assert len(load_demo(tmp_path / "demo.csv.gz").races) == 2
    assert np.all(collected.primitives.movements[:, 1] >= 0)
    assert collected.primitives.n_races == 2


def test_the_key_mapping_is_drivable_by_tapping_keys(track_driving_cfg):
    """A player who only presses and releases keys (no analogue input) gets round E-Track 5."""
    from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver

    env = registry.build("simulator", {**track_driving_cfg, "laps": 1})
    # the player's wish each tick, from the scripted driver's plan (steady, 100 ms reaction)
    wish = ScriptedDriver(
        env,
        DriverProfile(
            reaction_ms=100,
            steer_noise=0,
            pedal_noise=0,
            speed_noise_mps=0,
            hold_min_ms=20,
            hold_median_ms=20,
            steer_step=0.001,
            pedal_step=0.01,
        ),
        np.random.default_rng(0),
    )
    _, info = env.reset(seed=0)
    wish.reset(info)
    feel, controls = ControlFeel(), ControlState()
    for _ in range(6000):
        steer, accel, brake = wish.act()
        keys = {
            "left": steer > controls.steer + 0.03,
            "right": steer < controls.steer - 0.03,
            "up": accel > 0.3,
            "down": brake > 0.1,
        }
        action = controls.update(feel, speed_mps=info["speed_mps"], **keys)
        _, _, terminated, truncated, info = env.step(np.asarray(action, np.float32))
        wish.observe(info)
        if terminated or truncated:
            break
    assert info["finished"] and not info["off_track"]
    assert len(info["lap_times_s"]) == 1 and info["lap_times_s"][0] < 90.0


def test_without_a_display_the_keyboard_demonstrator_stops_with_one_line(monkeypatch, tmp_path):
    import sys

    from macrolab.errors import MacrolabError

    for name in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(MacrolabError, match="needs a display.*demonstrator=scripted"):
        collect_demonstrations(
            {"name": "track_driving"}, {"name": "keyboard"}, None, 0, tmp_path / "x"
        )
    assert not (tmp_path / "x").exists()
