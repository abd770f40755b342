"""A multirun that obeys Ctrl-C and the death of its launcher.

Ctrl-C in a terminal sends SIGINT to the whole process group: the launching process and every
joblib (loky) worker. Left alone, joblib answers it in the launcher by killing the workers, so
a job dies before it saves its checkpoint or marks its MLflow run. Here instead:

* the launcher (:class:`SweepInterruptCallback`, a Hydra callback) takes the first Ctrl-C as
  "stop the sweep": it leaves a marker in the sweep folder and waits. Each running job has the
  signal too: training stops at the next block, saves its checkpoint, the run is marked KILLED,
  and the job writes ``resume.txt`` (the command that continues it) and returns. A job not yet
  started sees the marker and does not start (its ``resume.txt`` says how to run it). Then the
  launcher prints one ``resume:`` line per job and exits with status 130. A second Ctrl-C stops
  at once, as joblib does.
* a worker dies with its launcher (:func:`die_with_launcher`: Linux's parent-death signal), so
  a SIGKILL of the launcher leaves no worker training on; the runs it leaves RUNNING are marked
  FAILED at the next start (:func:`macrolab.experiment.tracking.fail_stale_runs`).
"""

from __future__ import annotations

import contextlib
import os
import shlex
import signal
import sys
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

LAUNCHER_PID_ENV = "MACROLAB_LAUNCHER_PID"
MARKER = ".interrupted"
RESUME_FILE = "resume.txt"
from macrolab import INTERRUPTED_EXIT_CODE  # noqa: E402

_state: dict[str, Any] = {"interrupted": False, "sweep_dir": None, "previous": None, "ended": False}


def sweep_interrupted(sweep_dir: str | os.PathLike[str] | None = None) -> bool:
    """True once this sweep was interrupted (in this process, or the marker in its folder)."""
    if _state["interrupted"]:
        return True
    folder = sweep_dir if sweep_dir is not None else _current_sweep_dir()
    return folder is not None and (Path(folder) / MARKER).exists()


def mark_interrupted(sweep_dir: str | os.PathLike[str] | None = None) -> None:
    """Record that the sweep stops: later jobs do not start."""
    _state["interrupted"] = True
    folder = sweep_dir if sweep_dir is not None else _current_sweep_dir()
    if folder is not None:
        with contextlib.suppress(OSError):
            Path(folder).mkdir(parents=True, exist_ok=True)
            (Path(folder) / MARKER).touch()


def _current_sweep_dir() -> str | None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.MULTIRUN:
        return None
    return str(HydraConfig.get().sweep.dir)


def resume_command(checkpoint: str | os.PathLike[str] | None) -> str:
    """The command that runs this job again alone, from ``checkpoint`` if there is one."""
    from hydra.core.hydra_config import HydraConfig

    overrides: list[str] = []
    if HydraConfig.initialized():
        overrides = [o for o in HydraConfig.get().overrides.task if not o.startswith("hydra.")]
        overrides = [o for o in overrides if not o.startswith("training.resume=")]
    words = ["macrolab", "hydra.mode=RUN", *overrides]
    if checkpoint is not None:
        words.append(f"training.resume={checkpoint}")
    return " ".join(shlex.quote(word) for word in words)


def write_resume(job_dir: str | os.PathLike[str] | None, line: str) -> None:
    """Leave the job's resume line in its folder, for the launcher to print."""
    if job_dir is None:
        return
    with contextlib.suppress(OSError):
        Path(job_dir).mkdir(parents=True, exist_ok=True)
        (Path(job_dir) / RESUME_FILE).write_text(line + "\n", encoding="utf-8")


def die_with_launcher() -> None:
    """In a worker process of a multirun, ask Linux to kill it when its launcher dies.

    ``prctl(PR_SET_PDEATHSIG, SIGKILL)``; a no-op in the launcher itself, for workers of other
    launchers (submitit, ray: not children of the launcher) and off Linux.
    """
    launcher = os.environ.get(LAUNCHER_PID_ENV)
    if not launcher or not launcher.isdigit() or int(launcher) == os.getpid():
        return
    if os.getppid() != int(launcher) or not sys.platform.startswith("linux"):
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        if os.getppid() != int(launcher):  # it died before the signal was asked for
            os._exit(1)


def stop_idle_workers(*, wait: bool = False) -> None:
    """After the last job, in the launcher: its joblib (loky) workers, idle now, told to stop.

    Left to interpreter exit, loky waits for each worker's own shutdown (seconds: a worker
    that holds mlflow, numba and matplotlib takes that long to tear its modules down), after
    the report; asked here (``wait=False``), they stop while the report is written, and
    :func:`exit_now` then finds them gone. A no-op without loky workers.
    """
    loky = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(loky, "_executor", None)
    if executor is not None:
        with contextlib.suppress(Exception):  # at exit, best effort
            executor.shutdown(wait=wait)


def exit_if_multirun_done() -> None:
    """In a ``macrolab*`` command whose multirun has just ended (not interrupted): exit now
    (:func:`exit_now`). Otherwise, or when called as a library, return."""
    command = os.path.basename(sys.argv[0] if sys.argv else "")
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)  # python -m macrolab.apps...
    if not (
        command.startswith("macrolab") or str(getattr(spec, "name", "")).startswith("macrolab.")
    ):
        return
    if _state["ended"] and not _state["interrupted"]:
        exit_now(0)


def exit_now(code: int = 0) -> None:
    """End the launching process of a finished multirun at once: the workers joined, the
    ``atexit`` handlers run (logging flushed, MLflow's and macrolab's own), the output flushed,
    and then ``os._exit``, skipping only the teardown of the interpreter's modules (2-5 s with
    mlflow, scipy and matplotlib imported, for nothing: the process ends)."""
    import atexit

    stop_idle_workers(wait=True)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def resolved_node(config: DictConfig, key: str) -> Any:
    """A node of the launching process's config, interpolations (``${hydra:...}``) resolved."""
    if not HydraConfig.initialized():
        HydraConfig.instance().set_config(config)
    node = OmegaConf.select(config, key, throw_on_missing=False)
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node


class SweepInterruptCallback(Callback):
    """In the launching process: the first Ctrl-C stops the sweep after every job has saved."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        os.environ[LAUNCHER_PID_ENV] = str(os.getpid())  # inherited by the workers
        _state.update(interrupted=False, ended=False,
                      sweep_dir=str(resolved_node(config, "hydra.sweep.dir")))  # fmt: skip
        import threading

        if threading.current_thread() is not threading.main_thread():
            return

        def on_sigint(signum: int, frame: Any) -> None:
            if _state["interrupted"]:  # a second Ctrl-C: stop now
                signal.signal(signal.SIGINT, signal.default_int_handler)
                raise KeyboardInterrupt
            mark_interrupted(_state["sweep_dir"])
            print(
                "interrupted: the running jobs save their checkpoints and stop "
                "(Ctrl-C again to stop at once)",
                file=sys.stderr,
                flush=True,
            )

        _state["previous"] = signal.signal(signal.SIGINT, on_sigint)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        stop_idle_workers()  # Hydra calls this before the report (end callbacks in reverse)
        if _state["previous"] is not None:
            signal.signal(signal.SIGINT, _state["previous"])
            _state["previous"] = None
        sweep_dir = _state["sweep_dir"]
        if not sweep_interrupted(sweep_dir):
            _state["ended"] = True  # the launcher may exit at once (exit_if_multirun_done)
            return
        lines = [
            path.read_text(encoding="utf-8").strip()
            for path in sorted(Path(sweep_dir).glob(f"*/{RESUME_FILE}"))
        ]
        for line in lines:
            print(line, file=sys.stderr, flush=True)
        print(
            f"interrupted: {len(lines)} jobs stopped; each 'resume:' line above continues one "
            "(the MLflow runs of those that had started are KILLED)",
            file=sys.stderr,
            flush=True,
        )
        raise SystemExit(INTERRUPTED_EXIT_CODE)
