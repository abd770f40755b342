"""The binary wire's format and the resumable paper_torcs, as far as they need no TORCS."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import macrolab_torcs.conf  # noqa: F401  (registers the resolver, as Hydra's import does)
from macrolab_torcs.process import (
    BIN_FIELDS,
    TorcsError,
    binary_action,
    parse_binary_state,
    parse_state,
)
from macrolab_torcs.resume import CHECKPOINT, MARKER, RESUME_FILE, ContinueSweep, job_checkpoint

ROBOT = Path(__file__).parents[1] / "src" / "macrolab_torcs" / "robot" / "macrolab_scr.cpp"


def binary_state(values, count=None) -> bytes:
    return struct.pack(f"<4sI{len(values)}d", b"MLS1", count or len(values), *values)


def test_a_binary_state_reads_back_every_field():
    values = [0.5 * i - 3.0 for i in range(len(BIN_FIELDS))]
    state = parse_state(binary_state(values))  # parse_state tells binary from text
    assert list(state) == list(BIN_FIELDS)
    assert list(state.values()) == values


def test_the_robot_sends_as_many_fields_as_the_client_reads():
    source = ROBOT.read_text()
    assert int(re.search(r"#define BIN_N_FIELDS (\d+)", source).group(1)) == len(BIN_FIELDS)
    size = int(eval(re.search(r"#define BIN_ACTION_SIZE \(([^)]*)\)", source).group(1)))  # noqa: S307
    action = binary_action(0.25, 1.0, 0.0)
    assert len(action) == size and action[:4] == b"MLA1"
    assert struct.unpack("<3d", action[8:]) == (0.25, 1.0, 0.0)


@pytest.mark.parametrize(
    "message",
    [binary_state([1.0] * (len(BIN_FIELDS) - 1)), binary_state([1.0] * len(BIN_FIELDS), 99)],
)
def test_a_robot_of_another_version_is_one_clear_error(message):
    with pytest.raises(TorcsError, match="another version"):
        parse_binary_state(message)


def test_the_resolver_finds_a_jobs_checkpoint_or_none(tmp_path):
    cfg = OmegaConf.create({"resume": f"${{macrolab_torcs_checkpoint:{tmp_path}}}"})
    assert cfg.resume is None and job_checkpoint(None) is None
    (tmp_path / CHECKPOINT).parent.mkdir()
    (tmp_path / CHECKPOINT).write_bytes(b"x")
    assert cfg.resume == str(tmp_path / CHECKPOINT)


def test_the_same_command_clears_what_a_stopped_sweep_left(tmp_path, capsys):
    (tmp_path / MARKER).touch()
    job = tmp_path / "0_human_seed0"
    (job / CHECKPOINT).parent.mkdir(parents=True)
    (job / CHECKPOINT).write_bytes(b"x")
    (job / RESUME_FILE).write_text("resume: ...\n")
    ContinueSweep().on_multirun_start(
        OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}})
    )
    assert not (tmp_path / MARKER).exists() and not (job / RESUME_FILE).exists()
    assert "continuing 0_human_seed0" in capsys.readouterr().out
