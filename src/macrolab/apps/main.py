"""``macrolab``: the main job (the paper's comparison, one job per arm x seed).

By default a Hydra multirun over ``macros=human_table1,pbd`` x 5 seeds on the joblib launcher;
``experiment=paper`` is the full experiment. See ``conf/config.yaml`` and ``docs/experiment.md``.
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any

from omegaconf import DictConfig

from macrolab.apps.hydra_app import INTERRUPTED_EXIT_CODE, hydra_app

# Jobs run side by side (joblib workers inherit this): one numba thread each, so workers x
# threads never oversubscribe the cores. Set before numba is imported anywhere.
os.environ.setdefault("NUMBA_NUM_THREADS", "1")


_CHECKED_SIMULATORS: dict[str, Any] = {}  # simulator config -> env, built once per process


def _check_job(cfg: DictConfig) -> None:
    """A job's config checked without its work (every job of a multirun, before the first)."""
    from macrolab.apps.hydra_app import resolved
    from macrolab.experiment.pipeline import checked_job

    settings = resolved(cfg)
    key = json.dumps(settings.get("simulator"), sort_keys=True, default=str)
    _CHECKED_SIMULATORS[key] = checked_job(settings, env=_CHECKED_SIMULATORS.get(key))


@hydra_app("config", check_job=_check_job)
def main(cfg: DictConfig) -> float:
    """Run one job; return its objective for sweepers (``hydra/sweeper=optuna`` minimises it).

    The objective is the greedy run's section time in seconds (``eval/section_time_s``), or for a
    run that did not finish a penalty above any finish: ``training.max_episode_s`` x (1 + the
    share of the section left); see :func:`macrolab.experiment.pipeline.objective_s`. Every
    metric is in the job's MLflow run and its ``result.json``.
    """
    from macrolab.execution.training import TrainingInterrupted
    from macrolab.experiment.pipeline import run_job

    try:
        result = run_job(cfg)
    except TrainingInterrupted as interrupted:  # Ctrl-C: the checkpoint is saved, the run KILLED
        print(f"interrupted: {interrupted}", file=sys.stderr, flush=True)
        raise SystemExit(INTERRUPTED_EXIT_CODE) from None
    time_s = result.metrics.get("eval/section_time_s")
    shown = f"{time_s:.3f} s" if time_s is not None else "did not finish"
    print(
        f"[{result.arm} seed {result.seed}] eval section time {shown}; "
        f"demonstrator {result.metrics.get('demo/section_time_s', float('nan')):.3f} s; "
        f"{result.seconds.get('total', 0.0):.0f} s ({result.out_dir})",
        flush=True,
    )
    return result.objective


if __name__ == "__main__":
    main()
