"""macrolab-generate as a user calls it: composed configs, the command line, an installed wheel."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from macrolab.apps.generate import example_csv, run, settings_from_config
from macrolab.errors import ConfigError, DataFileError, MacrolabError, UnknownComponentError
from macrolab.generation.library import MacroLibrary

REPO = Path(__file__).resolve().parents[2]


def composed(*overrides: str):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        return compose(config_name="generate", overrides=list(overrides))


def test_defaults_compose_to_the_paper_setting():
    cfg = composed()
    assert cfg.k == 40 and cfg.eps_duration_ms == 1500 and cfg.seed == 0
    assert cfg.distance.name == "diff" and cfg.selector.name == "maximin"
    settings = settings_from_config(cfg)
    assert settings.input == example_csv() and settings.input.is_file()


@pytest.mark.parametrize(
    "overrides",
    [
        ("k=12",),
        ("k=8", "eps_duration_ms=400", "distance=dtw", "selector=kmedoids", "seed=3"),
        ("k=5", "selector=random", "seed=1", "figure_file=null"),
    ],
    ids=["maximin-diff", "kmedoids-dtw", "random-nofigure"],
)
def test_composed_run_writes_library_and_figure(tmp_path, overrides, capsys):
    cfg = composed(*overrides, f"output={tmp_path}")
    settings = settings_from_config(cfg)
    result = run(settings, settings.output)
    library = MacroLibrary.load(tmp_path / "macro_library.json")
    assert len(library) == cfg.k == len(result.indices)
    assert library.metadata["selector"]["name"] == cfg.selector.name
    assert library.metadata["eps_duration_ms"] == cfg.eps_duration_ms
    assert all(m.total_ms <= cfg.eps_duration_ms for m in library.macros)
    assert (tmp_path / "macros.png").exists() == (cfg.figure_file is not None)
    out = capsys.readouterr().out
    assert "candidates" in out and f"selected    {cfg.k} by {cfg.selector.name}" in out


def test_other_movements_from_config(tmp_path, capsys):
    csv = tmp_path / "jumps.csv"
    csv.write_text("race,jump,turn,duration_ms\n0,1,2,100\n0,3,1,200\n1,0,0,300\n")
    cfg = composed(f"input={csv}", "movement_names=[jump,turn]", "k=3", f"output={tmp_path}")
    settings = settings_from_config(cfg)
    run(settings, settings.output)
    library = MacroLibrary.load(tmp_path / "macro_library.json")
    assert library.movement_names == ("jump", "turn") and len(library) == 3


def test_same_config_and_seed_same_library(tmp_path):
    texts = []
    for name in ("a", "b"):
        cfg = composed(
            "k=6", "selector=kmedoids", "seed=7", f"output={tmp_path / name}", "figure_file=null"
        )
        settings = settings_from_config(cfg)
        run(settings, settings.output, echo=lambda _: None)
        texts.append((tmp_path / name / "macro_library.json").read_text())
    assert texts[0] == texts[1]


@pytest.mark.parametrize(
    ("overrides", "error", "message"),
    [
        (("k=0",), ConfigError, "k must be a whole number > 0"),
        (("eps_duration_ms=-5",), ConfigError, "eps_duration_ms must be a number > 0"),
        (("+eps_duraton_ms=100",), ConfigError, "unknown key 'eps_duraton_ms'"),
        (("+selector.max_iters=3", "selector=kmedoids"), ConfigError, "unknown key 'max_iters'"),
        (("distance.window_ticks=-1", "distance=dtw"), ConfigError, "window_ticks"),
        (("input=/nonexistent/p.csv",), DataFileError, "no such file"),
        (("seed=-1",), ConfigError, "seed must be"),
        (("movement_scale=loud",), ConfigError, "movement_scale must be one of"),
        # distance.window_ticks=abc: refused by the schema as Hydra composes (tests/test_schemas.py)
        (("selector=kmedoids", "selector.init=foo"), ConfigError, "selector.init"),
        (("movement_scale={steer:abc}",), ConfigError, "movement_scale.steer must be a finite"),
        (("movement_scale={steer:0}",), ConfigError, "movement_scale.steer must be a finite"),
        (("movement_scale={wheel:1}",), ConfigError, "movement_scale: unknown movements"),
    ],
)
def test_config_errors_stop_before_work(overrides, error, message):
    cfg = composed(*overrides)
    with pytest.raises(error, match=message):
        settings_from_config(cfg)


def test_unknown_component_name_in_a_user_config():
    from macrolab.generation.stage import check_components

    with pytest.raises(UnknownComponentError, match="known distance names: .*diff.*dtw"):
        check_components({"name": "euclid"}, {"name": "maximin"})


def test_k_beyond_candidates_writes_nothing(tmp_path):
    cfg = composed("k=100000", f"output={tmp_path / 'out'}")
    settings = settings_from_config(cfg)
    with pytest.raises(MacrolabError, match="only .* candidates"):
        run(settings, settings.output)
    assert not (tmp_path / "out").exists()


def cli(args, cwd, env=None):
    return subprocess.run(
        [sys.executable, "-m", "macrolab.apps.generate", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


def test_command_line_from_another_directory(tmp_path):
    done = cli(["k=10", "figure_max_macros=4"], cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (run_dir,) = list((tmp_path / "outputs" / "generate").glob("*/*"))
    assert (run_dir / "macro_library.json").is_file() and (run_dir / "macros.png").is_file()
    assert (run_dir / ".hydra" / "config.yaml").is_file()
    assert "selected    10 by maximin over diff" in done.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["input=bad.csv"], "bad.csv, row 3: steer is 'abc', expected a number"),
        (["k=0"], "k must be a whole number > 0, got 0"),
        (["+kk=1"], "unknown key 'kk'"),
        (["kk=1"], "kk: no such key in the config (misspelt?); to add a new key, write +kk=1"),
        (["distance.window=3"], "distance.window: no such key in the config"),
        (["distance=nope"], "distance=nope: no config 'nope' in group 'distance'; available: diff"),
        (["-m", "selector=maximin,nope"], "selector=nope: no config 'nope' in group 'selector'"),
        (["selector=maximin,random"], "add -m (--multirun)"),
        (["movement_scale={steer:"], "cannot read the override 'movement_scale={steer:'"),
        (["k=${oops}"], "k: cannot resolve its interpolation: Interpolation key 'oops' not found"),
    ],
)
def test_command_line_user_error_is_one_line_and_writes_nothing(tmp_path, args, message):
    (tmp_path / "bad.csv").write_text(
        "race,steer,accel,brake,duration_ms\n0,0,0,0,100\n0,abc,0,0,100\n"
    )
    done = cli(args, cwd=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], done.stderr
    assert "Traceback" not in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_a_refused_run_keeps_the_folders_the_user_made(tmp_path):
    """output= a folder the user made (empty, inside another one they made): a refused run
    removes only what it made itself (Hydra's .hydra/ and log), never the user's folders."""
    (tmp_path / "bad.csv").write_text("race,steer,accel,brake,duration_ms\n0,abc,0,0,100\n")
    (tmp_path / "parent" / "myout").mkdir(parents=True)
    done = cli(["input=bad.csv", "output=parent/myout"], cwd=tmp_path)
    assert done.returncode == 2 and done.stderr.startswith("error: "), done.stderr
    assert (tmp_path / "parent" / "myout").is_dir()
    assert list((tmp_path / "parent" / "myout").iterdir()) == []
    # and the folders a refused run made itself are gone
    done = cli(["input=bad.csv", "output=made/by/run"], cwd=tmp_path)
    assert done.returncode == 2
    assert not (tmp_path / "made").exists()


@pytest.mark.slow
def test_installed_wheel_runs_from_another_directory(tmp_path):
    """A non-editable install (wheel into a plain folder) finds its configs and example data."""
    wheel_dir, site, work = tmp_path / "wheel", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "wheel", "--no-deps", "-w", str(wheel_dir), str(REPO)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    (wheel,) = wheel_dir.glob("macrolab-*.whl")
    subprocess.run(
        [*pip, "install", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import macrolab; print(macrolab.__file__)"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert Path(where.stdout.strip()).is_relative_to(site)
    done = cli(["k=6", "selector=kmedoids", "output=lib"], cwd=work, env=env)
    assert done.returncode == 0, done.stderr
    library = json.loads((work / "lib" / "macro_library.json").read_text())
    assert len(library["macros"]) == 6
    assert str(site) in library["metadata"]["source"]  # the example shipped inside the wheel
    assert (work / "lib" / "macros.png").is_file()


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["k=5", "distance=dtw", "distance.window_ticks=3"],
        ["-m", "selector=maximin,kmedoids", "seed=0,1"],
        ["-m", "hydra/launcher=joblib", "distance=glob(*)"],
        ["--help"],
        ["--cfg", "job", "selector=random"],
        ["+extra=1"],
    ],
)
def test_command_line_precheck_lets_valid_command_lines_through(argv):
    from macrolab.apps.hydra_app import command_line_error

    assert command_line_error("generate", argv) is None


def test_command_line_precheck_yields_to_hydra_full_error(monkeypatch):
    from macrolab.apps.hydra_app import command_line_error

    assert command_line_error("generate", ["distance=nope"]).startswith("distance=nope")
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    assert command_line_error("generate", ["distance=nope"]) is None


def test_command_line_precheck_reads_a_users_config_dir(tmp_path):
    """--config-dir is on the search path as Hydra puts it: its options count, its mistakes too."""
    from macrolab.apps.hydra_app import command_line_error

    (tmp_path / "distance").mkdir()
    (tmp_path / "distance" / "mine.yaml").write_text("name: dtw\nwindow_ticks: 3\n")
    (tmp_path / "typo.yaml").write_text(
        "defaults:\n  - generate\n  - override distance: nope\n  - _self_\n"
    )
    config_dir = ["--config-dir", str(tmp_path)]
    assert command_line_error("generate", [*config_dir, "distance=mine"]) is None
    assert "available: diff, dtw, mine" in command_line_error(
        "generate", [*config_dir, "distance=other"]
    )
    assert command_line_error("generate", [*config_dir, "--config-name", "typo"]).startswith(
        "a config's defaults list: distance=nope: no config 'nope'"
    )
    assert command_line_error("generate", ["--config-dir", str(tmp_path / "no")]).startswith(
        "--config-dir "
    )


@pytest.mark.parametrize(
    "config, argv, message",
    [
        ("train", ["simulator.action_noise_std={steer:0.02}"],
         "simulator.action_noise_std: the config has this mapping but no entry 'steer' in it; "
         "to add entries, write ++simulator.action_noise_std={steer:0.02}"),
        ("config", ["hydra.mode=RUNN"],
         "hydra.mode=RUNN: Invalid value 'RUNN', expected one of [RUN, MULTIRUN]"),
        ("generate", ["kk=3"],
         "kk: no such key in the config (misspelt?); to add a new key, write +kk=3"),
    ],
    ids=["entry-in-a-mapping", "enum-value", "misspelt-key"],
)  # fmt: skip
def test_command_line_precheck_says_what_hydra_refused(config, argv, message):
    from macrolab.apps.hydra_app import command_line_error

    assert command_line_error(config, argv).startswith(message)


def test_a_config_file_that_is_not_yaml_is_one_line(tmp_path):
    from macrolab.apps.hydra_app import command_line_error

    bad = tmp_path / "distance" / "bad.yaml"
    bad.parent.mkdir()
    bad.write_text("name: diff\nalpha: [0.1\n")
    problem = command_line_error("generate", ["--config-dir", str(tmp_path), "distance=bad"])
    assert problem.startswith(f"{bad}, line 3: not valid YAML: while parsing a flow sequence")


def test_a_sweep_with_a_bad_value_stops_before_its_first_job(tmp_path):
    from macrolab.apps.generate import settings_from_config
    from macrolab.apps.hydra_app import command_line_error

    problem = command_line_error("generate", ["-m", "k=3,0"], check_job=settings_from_config)
    assert problem == "k=0: k must be a whole number > 0, got 0"
    assert command_line_error("generate", ["-m", "k=3,5"], check_job=settings_from_config) is None


# Runs the app in a fresh process, counting Hydra's compositions (a spy that calls through)
# and listing the macrolab modules the run imported.
COUNTED_RUN = """
import sys
from hydra._internal.config_loader_impl import ConfigLoaderImpl
calls = []
load = ConfigLoaderImpl.load_configuration
def counted(self, *args, **kwargs):
    calls.append(kwargs.get("config_name"))
    return load(self, *args, **kwargs)
ConfigLoaderImpl.load_configuration = counted
from macrolab.apps.generate import main
sys.argv = ["macrolab-generate", *sys.argv[1:]]
try:
    main()
finally:
    print("compositions", len(calls))
    print("modules", " ".join(sorted(m for m in sys.modules if m.startswith("macrolab"))))
"""


def counted_run(args, cwd, env=None):
    done = subprocess.run(
        [sys.executable, "-c", COUNTED_RUN, *args],
        cwd=cwd, capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    report = dict(line.split(" ", 1) for line in done.stdout.splitlines() if " " in line)
    return done, int(report["compositions"]), set(report["modules"].split())


def test_a_run_composes_once_and_imports_no_other_kind(tmp_path):
    done, compositions, modules = counted_run(["k=3", f"output={tmp_path}"], cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert compositions == 1
    assert (tmp_path / "macro_library.json").is_file() and (tmp_path / "macros.png").is_file()
    assert {"macrolab.generation.distances", "macrolab.generation.selectors"} <= modules
    other_kinds = {"macrolab.execution.learners", "macrolab.execution.rewards",
                   "macrolab.execution.callbacks", "macrolab.execution.training",
                   "macrolab.demonstrations.demonstrators"}  # fmt: skip
    assert not modules & other_kinds


def test_a_refused_run_composes_once_too(tmp_path):
    done, compositions, _ = counted_run(["k=0"], cwd=tmp_path)
    assert done.returncode == 2 and done.stderr.startswith("error: k must be a whole number")
    assert compositions == 1 and list(tmp_path.iterdir()) == []


def test_the_composed_once_run_keeps_what_hydras_own_run_writes(tmp_path):
    """The same run folder, config copy and Hydra config as when Hydra composes (its path is
    taken with HYDRA_FULL_ERROR=1, which skips the check)."""
    written = {}
    for name, env in (("hydra", {"HYDRA_FULL_ERROR": "1"}), ("once", {})):
        out = tmp_path / name
        done = cli(["k=3", "figure_file=null", f"output={out}"], tmp_path, {**os.environ, **env})
        assert done.returncode == 0, done.stderr
        (copy,) = (out / ".hydra").iterdir()
        written[name] = {
            file: (copy / file).read_text().replace(str(out), "OUT")
            for file in ("config.yaml", "hydra.yaml", "overrides.yaml")
        }
        assert (out / "generate.log").read_text().count("INFO") == 2
    assert written["once"] == written["hydra"]
    assert "- hydra.mode=RUN" in written["once"]["hydra.yaml"]


def test_a_plugin_of_another_kind_is_not_imported_once_its_kinds_are_known(tmp_path):
    """The first run imports every plugin and records the kinds each registers; the next
    imports only those that register a distance or selector, and a plugin's distance works."""
    pytest.importorskip("macrolab_tslib")
    cache = tmp_path / "cache" / "schemas-py.json"
    env = {**os.environ, "MACROLAB_SCHEMA_CACHE": str(cache)}
    args = ["distance=tslib_dtw", "k=3", "figure_file=null", f"output={tmp_path / 'out'}"]
    runs = [counted_run(args, tmp_path, env) for _ in range(2)]
    for done, compositions, modules in runs:
        assert done.returncode == 0, done.stderr
        assert compositions == 1 and "macrolab_tslib.distances" in modules
    library = MacroLibrary.load(tmp_path / "out" / "macro_library.json")
    assert library.metadata["distance"]["name"] == "tslib_dtw"
    recorded = json.loads(cache.with_name("plugin-kinds-py.json").read_text())["kinds"]
    assert "distance" in recorded["tslib = macrolab_tslib.components"]
    other = [label for label, kinds in recorded.items() if not {"distance", "selector"} & {*kinds}]
    for label in other:  # e.g. macrolab-torcs: a simulator only
        module = label.split(" = ")[1]
        assert module in runs[0][2] and module not in runs[1][2]
