"""``macrolab``: the main job (the paper's comparison, one job per arm x seed).

By default a Hydra multirun over ``macros=human_table1,pbd`` x 5 seeds on the joblib launcher;
``experiment=paper`` is the full experiment. See ``conf/config.yaml`` and ``docs/experiment.md``.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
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
    from macrolab.experiment.pipeline import checked_settings

    settings = resolved(cfg)
    key = json.dumps(settings.get("simulator"), sort_keys=True, default=str)
    _CHECKED_SIMULATORS[key] = checked_settings(settings, env=_CHECKED_SIMULATORS.get(key))


def _when_done() -> None:
    """A finished multirun's launcher exits at once (its workers joined, atexit run)."""
    from macrolab.experiment.interrupts import exit_if_multirun_done

    exit_if_multirun_done()


@hydra_app("config", check_job=_check_job, when_done=_when_done)
def main(cfg: DictConfig) -> float:
    """Run one job; return its objective for sweepers (``hydra/sweeper=optuna`` minimises it).

    The objective is the greedy run's section time in seconds (``eval/section_time_s``), or for a
    run that did not finish a penalty above any finish: ``training.max_episode_s`` x (1 + the
    share of the section left); see :func:`macrolab.experiment.pipeline.objective_s`. Every
    metric is in the job's MLflow run and its ``result.json``.

    Ctrl-C: one job alone prints the ``training.resume=`` line and exits 130; a job of a
    multirun leaves its resume line for the launcher, which prints every job's and exits 130
    (see :mod:`macrolab.experiment.interrupts`).
    """
    from macrolab.execution.training import TrainingInterrupted
    from macrolab.experiment import interrupts
    from macrolab.experiment.pipeline import run_job

    interrupts.die_with_launcher()
    sweep_dir = interrupts._current_sweep_dir()
    job_dir = _job_dir()
    if sweep_dir is not None and interrupts.sweep_interrupted(sweep_dir):
        interrupts.write_resume(
            job_dir, f"resume: {interrupts.resume_command(None)}  # not started"
        )
        return float("nan")  # not run: a sweeper counts the trial as failed
    try:
        result = run_job(cfg)
    except TrainingInterrupted as interrupted:  # Ctrl-C: the checkpoint is saved, the run KILLED
        if sweep_dir is None:
            print(f"interrupted: {interrupted}", file=sys.stderr, flush=True)
            raise SystemExit(INTERRUPTED_EXIT_CODE) from None
        interrupts.mark_interrupted(sweep_dir)
        command = interrupts.resume_command(interrupted.checkpoint)
        interrupts.write_resume(
            job_dir, f"resume: {command}  # after episode {interrupted.episode}"
        )
        return {}
    except KeyboardInterrupt:
        if sweep_dir is None:
            raise
        interrupts.mark_interrupted(sweep_dir)
        saved = Path(job_dir or ".") / "training" / "checkpoint.npz"  # pipeline's training folder
        command = interrupts.resume_command(saved if saved.is_file() else None)
        interrupts.write_resume(
            job_dir,
            f"resume: {command}  # from {'its last' if saved.is_file() else 'before its first'} checkpoint",
        )
        return {}
    time_s = result.metrics.get("eval/section_time_s")
    shown = f"{time_s:.3f} s" if time_s is not None else "did not finish"
    print(
        f"[{result.arm} seed {result.seed}] eval section time {shown}; "
        f"demonstrator {result.metrics.get('demo/section_time_s', float('nan')):.3f} s; "
        f"{result.seconds.get('total', 0.0):.0f} s ({result.out_dir})",
        flush=True,
    )
    return result.objective


def _job_dir() -> str | None:
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get().runtime.output_dir if HydraConfig.initialized() else None


if __name__ == "__main__":
    main()
