"""MacroActions: macros as Discrete(K) for any Gymnasium RL library, on the real simulator."""

from __future__ import annotations

import warnings

import pytest

HUMAN = "pkg://macrolab.conf/macro_libraries/human_table1.yaml"
SIMULATOR = {"name": "track_driving", "end_m": 120.0}


def human_library():
    from macrolab.apps.train import resolve_library_path
    from macrolab.generation.library import MacroLibrary

    return MacroLibrary.load(resolve_library_path(HUMAN))


def macro_env(**kwargs):
    from macrolab.wrappers import macro_env

    return macro_env(human_library(), SIMULATOR, **kwargs)


@pytest.mark.parametrize("simulator", [SIMULATOR, {"name": "pymunk", "end_m": 120.0}],
                         ids=["track_driving", "pymunk"])  # fmt: skip
def test_macro_actions_passes_gymnasiums_env_checker(simulator):
    from gymnasium import spaces
    from gymnasium.utils.env_checker import check_env

    from macrolab.wrappers import macro_env

    env = macro_env(human_library(), simulator, max_episode_s=20.0)
    assert env.action_space == spaces.Discrete(40)
    assert env.observation_space == env.unwrapped.observation_space
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any complaint fails the test, but that it is a wrapper
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        # pymunk's features are unbounded (a property of the simulator, not of the wrapper)
        warnings.filterwarnings("ignore", message=".*Box observation space m.* is .*infinity")
        check_env(env, skip_render_check=True)


def test_a_step_is_the_executors_macro_with_ticks_and_game_time():
    """The same macros from the same reset: the wrapper's steps are the executor's decisions."""
    from macrolab.execution.executor import MacroExecutor
    from macrolab.execution.training import build_simulator
    from macrolab.wrappers import build_reward

    sequence = [2, 2, 36, 28, 33, 4, 28, 33, 28, 19] * 3
    env = macro_env(gamma=0.99, max_episode_s=30.0)
    observation, info = env.reset(seed=7)
    assert info["episode_ticks"] == 0
    steps = []
    for macro in sequence:
        observation, reward, terminated, truncated, info = env.step(macro)
        steps.append((reward, info["ticks"], terminated, truncated, info["reward_sum"]))
        assert info["macro"] == macro and info["discount"] == pytest.approx(0.99 ** info["ticks"])
        assert info["duration_s"] == pytest.approx(0.02 * info["ticks"])
        assert env.observation_space.contains(observation)
        if terminated or truncated:
            break
    assert info["game_time_s"] == pytest.approx(0.02 * sum(s[1] for s in steps))
    full = env.macros.ticks[env.macros.offsets[2] : env.macros.offsets[3]].sum()
    assert steps[0][1] == full  # a whole macro per step

    plain = build_simulator(SIMULATOR)
    executor = MacroExecutor(plain, env.macros, lambda o: 0, build_reward("progress", plain),
                             gamma=0.99, max_episode_ticks=1500)  # fmt: skip
    choices = iter(sequence)
    record = executor.run_episode(lambda state: next(choices), seed=7)
    assert [(d.reward, d.ticks, d.terminal, d.truncated) for d in record.decisions] == [
        s[:4] for s in steps
    ]
    assert record.ret == pytest.approx(sum(s[4] for s in steps))
    with pytest.raises(Exception, match="reset"):
        env.step(0)  # the episode ended


def test_the_time_limit_cuts_the_macro_and_truncates():
    env = macro_env(max_episode_s=0.5)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(2)  # 2 = full throttle, longer than 0.5 s
    assert truncated and not terminated and info["episode_ticks"] == 25


def test_the_default_reward_is_the_main_jobs():
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from macrolab.wrappers import MAIN_JOB_REWARD, reward_config

    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        main = compose("config")
    GlobalHydra.instance().clear()
    assert OmegaConf.to_container(main.reward) == reward_config() == reward_config(MAIN_JOB_REWARD)
    env = macro_env()
    assert env.reward.progress_per_m == main.reward.progress_per_m


def test_bad_arguments_are_one_line_errors():
    from macrolab.errors import ConfigError

    with pytest.raises(ConfigError, match="reward=nope: no config 'nope'; available: progress"):
        macro_env(reward="nope")
    with pytest.raises(ConfigError, match="gamma must be in"):
        macro_env(gamma=0.0)
    env = macro_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"not a macro index in \[0, 40\)"):
        env.step(40)


def test_stable_baselines3_learns_over_macros():
    """A few hundred macros' worth of SB3's PPO and DQN over MacroActions: the API fits."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import DQN, PPO

    env = macro_env(max_episode_s=20.0)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128
    observation, _ = env.reset(seed=0)
    action, _ = model.predict(observation, deterministic=True)
    assert env.action_space.contains(int(action))
    dqn = DQN("MlpPolicy", env, learning_starts=16, seed=0, device="cpu")
    dqn.learn(total_timesteps=64)
    assert dqn.num_timesteps == 64


def test_the_baselines_command_trains_and_reports_its_ticks(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    import json

    from macrolab.baselines import main

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "flat.json"
    main(["--actions", "primitives", "--steps", "64", "--n-steps", "64",
          "--set", "simulator.end_m=60", "--out", str(out)])  # fmt: skip
    result = json.loads(out.read_text())
    assert result["decisions_trained"] == 64
    # 5 ticks (100 ms) a decision, fewer only where an episode ended inside a hold
    assert 64 < result["training_ticks"] <= 64 * 5
    if result["training_episodes"] == 0:
        assert result["training_ticks"] == 64 * 5
    assert result["eval_finished"] == (result["eval_section_time_s"] is not None)
    assert "simulator ticks" in capsys.readouterr().out
    with pytest.raises(SystemExit) as ended:
        main(["--set", "simulator.nope=1", "--steps", "8"])
    assert ended.value.code == 2


def test_an_evaluation_is_filmed_as_it_was_driven(tmp_path):
    pytest.importorskip("moviepy")
    from types import SimpleNamespace

    from macrolab.execution.training import train
    from macrolab.wrappers import film_evaluation

    simulator = {"name": "track_driving", "end_m": 40.0}
    settings = {"simulator": simulator, "seed": 0, "training": {"episodes": 3, "progress": False}}
    result = train(simulator=simulator, discretiser={"name": "grid",
                   "features": {"progress_frac": {"low": 0.0, "high": 1.0, "bins": 4}}},
                   reward={"name": "progress"}, learner={"name": "monte_carlo"},
                   training=settings["training"], library=human_library(), seed=0)  # fmt: skip
    video = film_evaluation(settings, human_library(), result, tmp_path / "video")
    assert video.suffix == ".mp4" and video.stat().st_size > 1000
    claimed = {"completed": True, "section_time_s": 1.0}  # not what these macros drive
    wrong = SimpleNamespace(final=SimpleNamespace(**{**vars(result.final), **claimed}))
    with pytest.raises(Exception, match="filmed episode ended otherwise"):
        film_evaluation(settings, human_library(), wrong, tmp_path / "other")


@pytest.mark.slow
def test_a_main_job_with_tracking_video_logs_the_evaluation_film(tmp_path):
    """``macrolab tracking.video=true``: the job's MLflow run holds an MP4 under ``video/``."""
    pytest.importorskip("moviepy")
    import os
    import subprocess
    import sys

    from mlflow import MlflowClient

    env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy", PYTHONWARNINGS="ignore")
    env.pop("MACROLAB_ROOT", None)
    done = subprocess.run(
        [sys.executable, "-m", "macrolab.apps.main", "hydra.mode=RUN", "macros=human_table1",
         "demonstrator.races=1", "demonstrator.laps=1", "training.episodes=20",
         "training.eval_every=20", "evaluation.beam_search.enabled=false", "simulator.end_m=60",
         "tracking.experiment=video", "tracking.video=true"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    client = MlflowClient(f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}")
    single = client.get_experiment_by_name("video-single")  # a single job's experiment
    (run,) = client.search_runs([single.experiment_id])
    films = [a.path for a in client.list_artifacts(run.info.run_id, "video")]
    assert len(films) == 1 and films[0].endswith(".mp4"), films
