"""Every command-line app: a user mistake is one line, exit 2, and leaves no run folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

APPS = {
    "main": ["k=-1", "hydra.mode=RUN"],
    "generate": ["k=0"],
    "train": ["library=/no/such/library.json"],
    "record": ["demonstrator=scripted", "demonstrator.skill=abc"],
}


@pytest.mark.parametrize("app", sorted(APPS))
def test_a_refused_run_leaves_nothing_behind(app: str, tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", f"macrolab.apps.{app}", *APPS[app]],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    assert list(tmp_path.rglob("*")) == []


@pytest.mark.parametrize("app", ["train", "generate", "record"])
def test_output_holds_the_runs_own_hydra_folder(app: str, tmp_path: Path) -> None:
    """With ``output=`` Hydra's bookkeeping goes beside the results, not to a stray folder."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    import macrolab.apps.hydra_app  # noqa: F401  (registers the run folder's resolver)

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            given = compose(app, [f"output={tmp_path}"], return_hydra_config=True).hydra
            default = compose(app, [], return_hydra_config=True).hydra
    finally:
        GlobalHydra.instance().clear()
    assert given.run.dir == str(tmp_path) and given.output_subdir.startswith(".hydra/20")
    assert default.run.dir.startswith(f"outputs/{app}/") and default.output_subdir == ".hydra"
    assert given.job.name == app  # the log is <app>.log


VALID = {
    "config": ["hydra.mode=RUN"],
    "config multirun": [],
    "generate": [],
    "train": ["library=pkg://macrolab.conf/macro_libraries/human_table1.yaml"],
    "record": ["demonstrator=scripted"],
    "report": [],
}


@pytest.mark.parametrize("app", sorted(VALID))
def test_a_run_folder_that_cannot_be_made_is_one_line(
    app: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Hydra makes its run folder before any macrolab code runs; the pre-check names why not."""
    from macrolab.apps.hydra_app import command_line_error

    monkeypatch.chdir(tmp_path)
    (tmp_path / "outputs").write_text("a file where the run folders would go")
    problem = command_line_error(app.split()[0], VALID[app])
    assert problem is not None
    assert problem.startswith(f"{tmp_path / 'outputs'}: not a folder, so Hydra cannot make its")
    (tmp_path / "outputs").unlink()
    assert command_line_error(app.split()[0], VALID[app]) is None
    assert list(tmp_path.iterdir()) == []  # the check makes nothing


def test_import_macrolab_leaves_gymnasium_until_it_is_used():
    """``import macrolab`` does not import gymnasium (0.5 s a command), yet the ids are there the
    moment gymnasium is imported, whichever of its modules comes first."""
    import subprocess
    import sys

    code = (
        "import sys, macrolab; assert 'gymnasium' not in sys.modules, 'imported'\n"
        "import gymnasium.spaces, gymnasium\n"
        "print(gymnasium.spec('macrolab/TrackDriving-v0').entry_point)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "macrolab.simulators.track_driving.env:make_env"  # + noise


def test_help_lists_every_config_group_as_hydra_does():
    """``--help`` shares one copy of the config repository between Hydra's ~150 listings (7 of
    its 9 s); what it prints is what Hydra alone prints (``--hydra-help`` lists every group)."""
    import subprocess
    import sys

    def output(code: str) -> str:
        done = subprocess.run(
            [sys.executable, "-c", code, "--hydra-help"], capture_output=True, text=True,
            timeout=120,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        return done.stdout

    ours = output("from macrolab.apps.generate import main; main()")
    hydra_alone = output(
        "import hydra; from macrolab.apps.hydra_app import CONFIG_PATH, VERSION_BASE\n"
        "hydra.main(version_base=VERSION_BASE, config_path=CONFIG_PATH, "
        "config_name='generate')(lambda cfg: None)()"
    )
    assert "hydra/launcher: " in ours and ours == hydra_alone
