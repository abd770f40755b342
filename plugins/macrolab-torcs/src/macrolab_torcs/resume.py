"""``experiment=paper_torcs`` continues where it stopped when the same command runs again.

A TORCS multirun takes hours, so Ctrl-C or a kill must not cost its progress, and the user
should not have to paste one ``training.resume=`` line per job. Two pieces do it, both named in
``conf/experiment/paper_torcs.yaml``:

* the resolver ``${macrolab_torcs_checkpoint:<job folder>}`` gives the job's
  ``training/checkpoint.npz`` when one is there (``None`` otherwise), so
  ``training.resume`` picks up each job's last checkpoint (``training.keep_checkpoint`` keeps
  a finished job's, so a finished job is not trained again). It is registered when Hydra
  imports this plugin's config package, which every process that composes a job does;
* :class:`ContinueSweep`, a Hydra callback, removes the ``.interrupted`` marker a stopped run
  left in the (fixed) sweep folder, which would otherwise keep every job from starting.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

RESOLVER = "macrolab_torcs_checkpoint"
#: Where a macrolab job keeps its checkpoint, relative to the job's folder (the pipeline's).
CHECKPOINT = Path("training") / "checkpoint.npz"
#: The marker macrolab.experiment.interrupts leaves in a stopped sweep's folder.
MARKER = ".interrupted"
RESUME_FILE = "resume.txt"


def job_checkpoint(job_dir: str | None = None) -> str | None:
    """The checkpoint a job left in ``job_dir``, or None (start afresh)."""
    if not job_dir:
        return None
    path = Path(job_dir) / CHECKPOINT
    return str(path) if path.is_file() else None


def register_resolver() -> None:
    """Register :data:`RESOLVER` (idempotent)."""
    if not OmegaConf.has_resolver(RESOLVER):
        OmegaConf.register_new_resolver(RESOLVER, job_checkpoint, use_cache=False)


class ContinueSweep(Callback):
    """In the launcher: clear what a stopped run of the same sweep left, then run every job."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Remove the sweep folder's stop marker and old resume lines before any job starts."""
        folder = OmegaConf.select(config, "hydra.sweep.dir")
        if not folder:
            return
        sweep = Path(str(folder))
        with contextlib.suppress(OSError):
            (sweep / MARKER).unlink(missing_ok=True)
            for line in sweep.glob(f"*/{RESUME_FILE}"):
                line.unlink(missing_ok=True)
        done = sorted(p.parent.parent.name for p in sweep.glob(f"*/{CHECKPOINT}"))
        if done:
            print(f"paper_torcs: continuing {', '.join(done)} from their checkpoints", flush=True)


register_resolver()
