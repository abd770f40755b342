"""A statistical regression test of the experiment's main result: PbD against human-defined.

A reduced configuration of ``experiment=paper``, composed as a user would: the PbD library from
the bundled one-race demonstration (``macrolab/data/examples``, as the paper's one race; Maximin
over Diff with the experiment's ``movement_scale``), the human-defined Table 1 reconstruction,
both trained with the experiment's reward, learner and tiles for ``EPISODES`` episodes on
``SEEDS``; then the greedy section times of the two arms (a run that does not finish counted as
the episode limit, i.e. ranked last) are compared with the Mann-Whitney U test.
The direction asserted is the one measured under this reduced configuration (docs/experiment.md,
"The regression test"); a change that flips it, or makes it vanish, fails the test.

Run alone to print the figures: ``python tests/experiment/test_regression_result.py``.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf
from scipy import stats

#: The reduced configuration: episodes per run (epsilon decays over 3/4 of them, as in the
#: paper experiment's 6,000 of 8,000) and the training seeds of each arm.
EXPERIMENT = "paper"
EPISODES = 4000
SEEDS = tuple(range(6))
#: The test fails above this p-value (two-sided Mann-Whitney U) or with the other arm faster.
ALPHA = 0.05


def _settings() -> dict:
    with initialize_config_module("macrolab.conf", version_base=None):
        cfg = compose("config", overrides=[f"experiment={EXPERIMENT}", "macros=pbd"])
    OmegaConf.set_struct(cfg, False)
    for unused in ("paths", "tracking", "hydra"):  # where to write: resolved under Hydra only
        cfg.pop(unused, None)
    settings = OmegaConf.to_container(cfg, resolve=True)
    settings["training"].update(episodes=EPISODES, eval_every=EPISODES, checkpoint_every=EPISODES,
                                progress=False)  # fmt: skip
    settings["learner"]["epsilon_decay_episodes"] = EPISODES * 3 // 4
    return settings


def _libraries(settings: dict) -> dict:
    from macrolab.experiment.human_macros import table1_library
    from macrolab.generation.primitive_csv import read_primitive_csv
    from macrolab.generation.stage import generate_library

    example = resources.files("macrolab").joinpath("data/examples/e_track_5_scripted_race.csv")
    primitives = read_primitive_csv(str(example))
    pbd = generate_library(
        primitives,
        k=int(settings["k"]),
        eps_duration_ms=float(settings["eps_duration_ms"]),
        distance=settings["distance"],
        selector=settings["selector"] | {"progress": False},
        movement_scale=settings["macros"]["movement_scale"],
    ).library
    return {"human": table1_library(), "pbd": pbd}


def measure() -> dict[str, list[float]]:
    """Greedy section time per seed and arm (the episode limit when the run does not finish)."""
    from macrolab import registry
    from macrolab.execution.training import train

    settings = _settings()
    env = registry.build("simulator", settings["simulator"])
    limit = float(settings["training"]["max_episode_s"])
    times: dict[str, list[float]] = {}
    for arm, library in _libraries(settings).items():
        for seed in SEEDS:
            final = train(simulator=env, discretiser=settings["discretiser"],
                          reward=settings["reward"], learner=settings["learner"],
                          training=settings["training"], library=library, seed=seed).final  # fmt: skip
            times.setdefault(arm, []).append(
                float(final.section_time_s) if final.completed else limit
            )
    return times


@pytest.mark.slow
def test_pbd_is_faster_than_human_defined_under_the_reduced_configuration():
    times = measure()
    human, pbd = np.asarray(times["human"]), np.asarray(times["pbd"])
    test = stats.mannwhitneyu(pbd, human, alternative="two-sided")
    message = f"human {human.round(3).tolist()}, pbd {pbd.round(3).tolist()}, p = {test.pvalue:.2g}"
    assert np.median(pbd) < np.median(human), "the PbD arm is no longer faster: " + message
    assert test.pvalue < ALPHA, "the difference is no longer significant: " + message


if __name__ == "__main__":
    import time

    began = time.process_time()
    found = measure()
    for arm, values in found.items():
        print(arm, [round(v, 3) for v in values], round(float(np.mean(values)), 3))
    p = stats.mannwhitneyu(found["pbd"], found["human"], alternative="two-sided").pvalue
    print(f"Mann-Whitney p = {p:.3g}; CPU {time.process_time() - began:.0f} s")
