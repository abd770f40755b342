"""The one way macrolab's command-line apps are made Hydra apps.

Every app composes from the configs shipped inside the package (``pkg://macrolab.conf``, which
the repository's top-level ``conf/`` links to), so it behaves the same from an editable install,
from a plain ``pip install .`` and from any working directory. User errors raised inside the
task end the run with one line (see :mod:`macrolab.errors`).

Mistakes on the command line itself (``distance=nope``, a misspelt key ``kk=3``, a value of
the wrong type for its schema, an override Hydra cannot parse) are found before Hydra starts by
:func:`command_line_error`, which composes the config through Hydra's public compose API as
Hydra is about to (same search path, plugins included, same overrides; a multirun's jobs too)
and turns Hydra's and OmegaConf's multi-line reports into one line. It only reads configs: then
Hydra runs unchanged, with its own launchers, sweepers and multirun. A plain run (overrides
only) is not composed again: the checked config goes to Hydra's ``run_job`` as ``Hydra.run``
would pass it (:func:`_run_composed`; the same run folder, config copy, logs and callbacks), so
the config is composed once, not three times. Set ``HYDRA_FULL_ERROR=1`` to skip all this and
see Hydra's own report.
"""

from __future__ import annotations

import contextlib
import copy
import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf

from macrolab.errors import (
    USER_ERROR_EXIT_CODE,
    MacrolabError,
    environment_error,
    exit_on_user_error,
    mask_passwords,
)

CONFIG_PATH = "pkg://macrolab.conf"
VERSION_BASE = "1.3"
from macrolab import INTERRUPTED_EXIT_CODE  # noqa: E402 - re-exported for the apps

# The deepest folder on the way to this run's folder that existed before Hydra made the run
# folder (set when the command line is checked): a refused run removes empty folders only below
# it, so it never removes a folder the user made (``mkdir -p parent/out; ... output=parent/out``).
_EXISTING_BEFORE_RUN: list[Any] = []


def _if_given(value: Any, if_given: Any, if_null: Any) -> Any:
    return if_null if value is None else if_given


# ``hydra.run.dir: ${macrolab.if_given:${output},${output},outputs/train/...}``: a run given
# ``output=`` keeps Hydra's bookkeeping (its config, its log) beside its results, not in a stray
# folder; ``hydra.output_subdir`` gives each run there its own ``.hydra/<date>_<time>/``.
OmegaConf.register_new_resolver("macrolab.if_given", _if_given, replace=True)


def hydra_app(
    config_name: str,
    *,
    check_job: Callable[[DictConfig], Any] | None = None,
    when_done: Callable[[], None] | None = None,
    kinds: Sequence[str] | None = None,
) -> Callable[[Callable[[DictConfig], Any]], Callable[..., Any]]:
    """Turn ``task(cfg)`` into a Hydra entry point composing ``conf/<config_name>.yaml``.

    ``check_job(cfg)``, if given, validates one job's composed config without doing its work
    (raising :class:`MacrolabError`); a multirun calls it on each swept value before the first
    job starts, so a bad value in the last job of a sweep stops the sweep at once.
    ``when_done()``, if given, is called once Hydra has returned from a command-line run
    (the main job's: exit at once after a multirun, :func:`~macrolab.experiment.interrupts.exit_if_multirun_done`).
    ``kinds``, if given, are the only component kinds the config composes: only their schemas
    are stored (:func:`macrolab.apps.schemas.only_kinds`), not every component's.
    """

    def decorator(task: Callable[[DictConfig], Any]) -> Callable[..., Any]:
        def task_leaving_nothing_on_error(cfg: DictConfig) -> Any:
            try:
                return task(cfg)
            except Exception as error:
                if isinstance(error, MacrolabError) or environment_error(error) is not None:
                    remove_bookkeeping_only_run_dir()
                raise

        hydra_task = exit_on_user_error(task_leaving_nothing_on_error)
        hydra_main = hydra.main(
            version_base=VERSION_BASE, config_path=CONFIG_PATH, config_name=config_name
        )(hydra_task)

        def entry(cfg_passthrough: DictConfig | None = None) -> Any:
            from macrolab.apps import schemas

            with schemas.only_kinds(kinds):
                return composed_entry(cfg_passthrough)

        def composed_entry(cfg_passthrough: DictConfig | None) -> Any:
            import macrolab

            macrolab.started()
            try:
                _EXISTING_BEFORE_RUN.clear()
                if cfg_passthrough is None and _asks_for_help(sys.argv[1:]):
                    from macrolab.apps import schemas

                    schemas.help_only()  # the schemas from their cache: no component imported
                    text = help_text(config_name, sys.argv[1:])
                    if text is not None:
                        print(text)
                        raise SystemExit(0)
                if cfg_passthrough is None:
                    with _checked_command_line(config_name, sys.argv[1:], check_job) as checked:
                        problem, composed = checked
                        if problem is not None:
                            print(f"error: {mask_passwords(problem)}", file=sys.stderr, flush=True)
                            raise SystemExit(USER_ERROR_EXIT_CODE)
                        ran = composed is not None and _run_composed(
                            composed, config_name, hydra_task
                        )
                    if ran:  # the config composed for the check, run as Hydra runs it
                        if when_done is not None:
                            when_done()
                        return None
                returned = hydra_main(cfg_passthrough)
                if when_done is not None and cfg_passthrough is None:
                    when_done()
                return returned
            except KeyboardInterrupt:
                # Ctrl-C that the task did not handle itself (e.g. while Hydra composes)
                print("interrupted", file=sys.stderr, flush=True)
                raise SystemExit(INTERRUPTED_EXIT_CODE) from None

        entry.__doc__ = task.__doc__
        entry.__name__ = getattr(task, "__name__", "main")
        entry.__wrapped__ = task  # type: ignore[attr-defined]
        return entry

    return decorator


def _asks_for_help(argv: Sequence[str]) -> bool:
    return any(arg in ("--help", "-h", "--hydra-help") for arg in argv)


def help_text(config_name: str, argv: Sequence[str]) -> str | None:
    """``--help`` as Hydra prints it (the config's ``hydra.help.template``), through the public
    API, or None to leave it to Hydra (``--hydra-help``, ``--config-dir``, ...).

    Hydra lists the config groups with two ``get_group_options`` calls per group, each of which
    deep-copies the whole config repository (40 s here); the groups are read from the config
    sources once instead. The ``schema/...`` groups are left out: a config file starts from
    one, a user never picks one.
    """
    import string

    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import setup_globals
    from omegaconf import open_dict, read_write

    args = _parse_args(argv)
    if args is None or args.hydra_help or args.config_path or args.config_dir or args.cfg:
        return None
    if GlobalHydra.instance().is_initialized():
        return None
    name = args.config_name or config_name
    setup_globals()
    module = CONFIG_PATH.removeprefix("pkg://")
    with initialize_config_module(module, version_base=VERSION_BASE, job_name=name):
        cfg = compose(name, list(args.overrides), return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)
        groups = _config_groups(GlobalHydra.instance().config_loader().get_sources())
        template = str(cfg.hydra.help.template)
        job = copy.deepcopy(cfg)
        with read_write(job), open_dict(job):
            del job["hydra"]

        def listed(hydra: bool) -> str:
            return "".join(
                f"{group}: {', '.join(options)}\n"
                for group, options in sorted(groups.items())
                if (group == "hydra" or group.startswith("hydra/")) == hydra
                and not group.startswith("schema/")
            )

        return string.Template(template).substitute(
            FLAGS_HELP="(see --hydra-help)",
            HYDRA_CONFIG_GROUPS=listed(hydra=True),
            APP_CONFIG_GROUPS=listed(hydra=False),
            CONFIG=OmegaConf.to_yaml(job, resolve=args.resolve),
        )


def _config_groups(sources: Sequence[Any]) -> dict[str, list[str]]:
    """Every config group of the search path (``a/b``) with its options, as Hydra lists them."""
    from hydra.core.object_type import ObjectType

    groups: dict[str, list[str]] = {}

    def walk(parent: str) -> None:
        children: set[str] = set()
        for source in sources:
            if source.available() and (parent == "" or source.is_group(parent)):
                children.update(source.list(parent, ObjectType.GROUP))
        for child in sorted(children):
            group = f"{parent}/{child}" if parent else child
            options = {
                option
                for source in sources
                if source.available() and source.is_group(group)
                for option in source.list(group, ObjectType.CONFIG)
            }
            if options:
                groups[group] = sorted(options)
            walk(group)

    walk("")
    return groups


def remove_bookkeeping_only_run_dir() -> None:
    """Remove what Hydra wrote for this run when the run is refused or saved nothing.

    Called after a user error (and by apps on an interrupt with nothing saved), so a refused
    run leaves no output behind: its copy of the config (``.hydra/``), its log if empty or all
    that is left, then the run folder and its parents up to the working directory if empty. A folder
    given as ``output=`` keeps what earlier runs wrote there. Multirun folders are kept:
    other jobs share them.
    """
    import shutil
    from pathlib import Path

    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode == RunMode.MULTIRUN:
        return
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    if not run_dir.is_dir():
        return
    if hydra_cfg.output_subdir is not None:
        config_copy = run_dir / str(hydra_cfg.output_subdir)
        shutil.rmtree(config_copy, ignore_errors=True)
        _remove_empty_folders(config_copy.parent, up_to=run_dir)  # .hydra/ if it held only this
    log = run_dir / f"{hydra_cfg.job.name}.log"
    if log.is_file() and (log.stat().st_size == 0 or list(run_dir.iterdir()) == [log]):
        log.unlink()  # empty, or all that is left of the run
    existed = _EXISTING_BEFORE_RUN[-1] if _EXISTING_BEFORE_RUN else run_dir
    _remove_empty_folders(run_dir, up_to=Path(existed))


def _remove_empty_folders(folder: Any, *, up_to: Any) -> None:
    """Remove ``folder`` and its parents while they are empty, stopping at ``up_to`` (kept)."""
    up_to = up_to.resolve()
    for current in (folder.resolve(), *folder.resolve().parents):
        if current == up_to or up_to not in current.parents or any(current.iterdir()):
            return
        current.rmdir()


def _existing_folder_on_the_way(folder: Any) -> Any:
    """The deepest of ``folder`` and its parents that exists now."""
    for existing in (folder, *folder.parents):
        if existing.exists():
            return existing
    return folder.anchor


def resolved(cfg: DictConfig) -> dict[str, Any]:
    """``cfg`` as plain containers, without the ``hydra`` node; a bad interpolation is one line.

    ``macrolab.config.to_container`` turns a missing value or an interpolation that cannot be
    resolved (``k='${oops}'``) into a ``ConfigError`` naming the key.
    """
    from omegaconf import OmegaConf

    from macrolab.config import to_container

    if isinstance(cfg, DictConfig) and "hydra" in cfg:
        cfg = OmegaConf.masked_copy(cfg, [key for key in cfg if key != "hydra"])
    values = to_container(cfg)
    values.pop("hydra", None)
    return values


def command_line_error(
    config_name: str,
    argv: Sequence[str],
    *,
    check_job: Callable[[DictConfig], Any] | None = None,
) -> str | None:
    """One line saying what is wrong with the command-line overrides, or None.

    Composes through Hydra's public API (``initialize_config_module`` and ``compose``, with the
    same search path: plugins' config packages and ``--config-dir``): a plain run once, a
    multirun once per distinct composition of its jobs (see :func:`_sweep_job_error`). None
    when the command line is not a plain run or multirun (``--help``, ``--info``,
    ``--config-path``, ...) or when composing fails for a reason that is not the user's
    overrides (Hydra then reports it as it always does). A job that ``check_job`` refuses is
    one line too; any other exception from it propagates, so the check is never skipped.
    """
    with _checked_command_line(config_name, argv, check_job) as (problem, _):
        return problem


@contextlib.contextmanager
def _checked_command_line(
    config_name: str,
    argv: Sequence[str],
    check_job: Callable[[DictConfig], Any] | None,
) -> Iterator[tuple[str | None, DictConfig | None]]:
    """:func:`command_line_error`'s check, yielding ``(problem, composed)`` while Hydra is still
    initialised: ``composed`` is the config of a plain run (overrides only, no sweep, no
    ``--cfg``-like flag) that composed without a problem, which :func:`_run_composed` can run
    instead of Hydra composing it twice more; None otherwise."""
    if os.environ.get("HYDRA_FULL_ERROR") == "1":
        yield None, None
        return
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    from hydra_plugins.macrolab_searchpath import CONFIG_DIR_ENV

    args = _parse_args(argv)
    if args is None or args.help or args.hydra_help or args.info or args.shell_completion:
        yield None, None
        return
    if args.config_path or args.experimental_rerun:
        yield None, None
        return
    name = args.config_name or config_name
    overrides = list(args.overrides)
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except OverrideParseException as error:
        yield _parse_error(error), None
        return
    config_dir = None
    if args.config_dir is not None:
        config_dir = os.path.abspath(args.config_dir)
        if not os.path.isdir(config_dir):
            yield f"--config-dir {args.config_dir}: no such folder ({config_dir})", None
            return
    previous_dir = os.environ.pop(CONFIG_DIR_ENV, None)
    if config_dir is not None:
        os.environ[CONFIG_DIR_ENV] = config_dir  # the search-path plugin adds it
    try:
        with contextlib.ExitStack() as stack:
            fresh = not GlobalHydra.instance().is_initialized()
            if fresh:
                module = CONFIG_PATH.removeprefix("pkg://")
                stack.enter_context(
                    initialize_config_module(module, version_base=VERSION_BASE, job_name=name)
                )
            problem, composed = _composed_error(
                name, bool(args.multirun), overrides, parsed, check_job
            )
            plain = fresh and _plain_run(args) and not any(o.is_sweep_override() for o in parsed)
            yield problem, (composed if plain and problem is None else None)
    finally:
        os.environ.pop(CONFIG_DIR_ENV, None)
        if previous_dir is not None:
            os.environ[CONFIG_DIR_ENV] = previous_dir


def _plain_run(args: Any) -> bool:
    """The command line is a run and nothing else: overrides, ``--config-name``/``-dir``."""
    return not (args.multirun or args.cfg or args.version or args.resolve or args.package)


def _run_composed(cfg: DictConfig, config_name: str, task: Callable[[DictConfig], Any]) -> bool:
    """Run ``task`` on the config composed for the check, as Hydra's own run does after
    composing it (``Hydra.run``: log set-up, callbacks, ``run_job`` with its run folder, config
    copy and job log; a failing task reported by ``run_and_report``), so the config is composed
    once, not three times (0.15 s CPU each). False, leaving the run to Hydra, on a Hydra other
    than 1.3 (whose ``Hydra.run`` this follows; its internals may differ), if the internals it
    needs are not there, or if the config is not a plain run.
    """
    if not hydra.__version__.startswith("1.3."):
        return False
    try:
        from hydra._internal.callbacks import Callbacks
        from hydra._internal.utils import run_and_report
        from hydra.core.global_hydra import GlobalHydra
        from hydra.core.utils import configure_log, run_job
        from hydra.types import HydraContext, RunMode
    except ImportError:
        return False
    from omegaconf import open_dict, read_write

    if cfg.hydra.mode not in (None, RunMode.RUN):
        return False
    if cfg.hydra.mode is None:  # what Hydra adds to a run's overrides when no config sets it
        with read_write(cfg.hydra), open_dict(cfg.hydra):
            cfg.hydra.mode = RunMode.RUN
            cfg.hydra.overrides.hydra.append("hydra.mode=RUN")
    loader = GlobalHydra.instance().config_loader()

    def run() -> None:
        configure_log(cfg.hydra.hydra_logging, cfg.hydra.verbose)
        callbacks = Callbacks(cfg)
        callbacks.on_run_start(config=cfg, config_name=config_name)
        returned = run_job(
            hydra_context=HydraContext(config_loader=loader, callbacks=callbacks),
            task_function=task,
            config=cfg,
            job_dir_key="hydra.run.dir",
            job_subdir_key=None,
            configure_logging=True,
        )
        callbacks.on_run_end(config=cfg, config_name=config_name, job_return=returned)
        _ = returned.return_value  # a failed job raises here, as in Hydra

    run_and_report(run)
    return True


def _composed_error(
    name: str,
    multirun: bool,
    overrides: Sequence[str],
    parsed: Sequence[Any],
    check_job: Callable[[DictConfig], Any] | None,
) -> tuple[str | None, DictConfig | None]:
    """:func:`command_line_error`'s composing, inside an initialised Hydra: the problem, and the
    config of a plain run (None for a multirun)."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException, HydraException, MissingConfigException
    from hydra.types import RunMode

    try:
        loader = GlobalHydra.instance().config_loader()  # a glob(*) lists its group's options
        with_options = OverridesParser.create(config_loader=loader).parse_overrides(overrides)
        cfg = _compose(name, [_first_value(override) for override in with_options])
        if not (multirun or cfg.hydra.mode == RunMode.MULTIRUN):
            if any(override.is_sweep_override() for override in parsed):
                _compose(name, overrides)  # Hydra's own words: a sweep needs --multirun
            return _run_folder_error(cfg, multirun=False), cfg
        problem = _sweep_job_error(name, cfg, overrides, check_job)
        return problem or _run_folder_error(cfg, multirun=True), None
    except MissingConfigException as error:
        return _missing_config_error(error, parsed), None
    except ConfigCompositionException as error:
        return _composition_error(error), None
    except HydraException as error:  # another of Hydra's reports on the command line
        return _first_lines(str(error)), None
    except (MacrolabError, _NotComposed) as error:
        return " ".join(str(error).split()), None


class _NotComposed(Exception):
    """Composing failed for a reason Hydra reports with another exception (one line here)."""


def _compose(name: str, overrides: Sequence[str]) -> DictConfig:
    """Hydra's ``compose`` (with the ``hydra`` node); its own exceptions pass through, any
    other one (a file that is not YAML, Hydra's ValueErrors) becomes one :class:`_NotComposed`
    line. Exceptions from macrolab's checks are not caught here: they are bugs, and propagate."""
    from hydra import compose
    from hydra.errors import HydraException

    try:
        return compose(name, list(overrides), return_hydra_config=True)
    except HydraException:
        raise
    except Exception as error:
        reason = _yaml_error(error) or environment_error(error)
        raise _NotComposed(reason or f"{' '.join(overrides)}: {_first_lines(str(error))}") from None


def _parse_args(argv: Sequence[str]) -> Any:
    """Hydra's command-line flags (as ``hydra.main`` reads them), or None if they do not parse
    (argparse reports that itself when Hydra parses them again)."""
    import argparse

    parser = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    parser.add_argument("overrides", nargs="*")
    for flag in ("--help", "-h"):
        parser.add_argument(flag, action="store_true", dest="help")
    parser.add_argument("--hydra-help", action="store_true")
    parser.add_argument("--version", action="store_true")
    parser.add_argument("--cfg", "-c", choices=["job", "hydra", "all"])
    parser.add_argument("--resolve", action="store_true")
    parser.add_argument("--package", "-p")
    parser.add_argument("--run", "-r", action="store_true")
    parser.add_argument("--multirun", "-m", action="store_true")
    parser.add_argument("--shell-completion", "-sc", action="store_true")
    parser.add_argument("--config-path", "-cp")
    parser.add_argument("--config-name", "-cn")
    parser.add_argument("--config-dir", "-cd")
    parser.add_argument("--experimental-rerun")
    parser.add_argument("--info", "-i", const="all", nargs="?")
    try:
        args, unknown = parser.parse_known_args(list(argv))
    except (argparse.ArgumentError, SystemExit):
        return None
    return None if unknown else args


def _first_value(override: Any) -> str:
    """The override as a plain one: a sweep's first value (``k=3,0`` -> ``k=3``)."""
    if not override.is_sweep_override():
        return str(override.input_line)
    if not override.is_discrete_sweep():  # an interval (Optuna's): its sweeper chooses
        return ""
    key = override.get_key_element()
    return f"{key}={next(iter(override.sweep_string_iterator()))}"


def _run_folder_error(cfg: DictConfig, *, multirun: bool) -> str | None:
    """Why Hydra could not make its run (or multirun: sweep) folder, or None.

    Hydra makes it before any task code runs, and would end with a traceback.
    """
    from pathlib import Path

    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import setup_globals

    setup_globals()
    HydraConfig.instance().set_config(cfg)
    try:
        folder = Path(str(cfg.hydra.sweep.dir if multirun else cfg.hydra.run.dir)).absolute()
    except Exception:  # noqa: BLE001 - an interpolation Hydra will report in its own words
        return None
    _EXISTING_BEFORE_RUN.append(_existing_folder_on_the_way(folder))
    for existing in (folder, *folder.parents):
        if not existing.exists():
            continue
        if not existing.is_dir():
            return f"{existing}: not a folder, so Hydra cannot make its run folder {folder}"
        if not os.access(existing, os.W_OK | os.X_OK):
            return f"{existing}: cannot write here, so Hydra cannot make its run folder {folder}"
        return _no_space_error(existing, folder)
    return None


MIN_FREE_BYTES = 1024**2  # Hydra writes its config copy first; less than this is a full disk


def _no_space_error(existing: Any, folder: Any) -> str | None:
    """A full disk, or a file size limit (``ulimit -f``) too small for Hydra's own files."""
    import resource

    try:
        stats = os.statvfs(existing)
    except OSError:
        return None
    free = stats.f_bavail * stats.f_frsize
    if free < MIN_FREE_BYTES:
        return f"no space left on device writing {folder} ({free:,} bytes free on {existing})"
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY and soft < 16 * 1024:
        return (
            f"file size limit reached writing {folder}: ulimit -f allows {soft:,} bytes a file, "
            "too few for Hydra's copy of the config"
        )
    return None


def _yaml_error(error: BaseException) -> str | None:
    """A config file that is not valid YAML (a plugin's, or one of ``--config-dir``), or None."""
    import yaml

    while error is not None and not isinstance(error, yaml.YAMLError):
        error = error.__cause__ or error.__context__
    if error is None:
        return None
    mark = getattr(error, "problem_mark", None)
    where = f"{mark.name}, line {mark.line + 1}" if mark is not None else "a config file"
    problem = " ".join(
        part for part in (getattr(error, "context", None), getattr(error, "problem", None)) if part
    )
    return f"{where}: not valid YAML: {problem or error}"


# Up to this many jobs, and this many distinct compositions among them, a multirun's every job
# is checked before the first starts (composing takes ~0.3 s, a check ~0.06 s); a bigger sweep
# has each swept value checked once instead.
MAX_CHECKED_JOBS = 256
MAX_CHECKED_COMPOSITIONS = 16


def sweep_jobs(cfg: DictConfig, overrides: Sequence[str]) -> list[list[str]]:
    """The jobs of a multirun as Hydra's basic sweeper makes them: the product of
    ``hydra.sweeper.params`` and the command line's overrides, each job a list of overrides.

    Another sweeper (Optuna, ...) chooses its jobs as it goes: then its discrete sweeps on the
    command line are expanded the same way and its intervals left to it.
    """
    import itertools

    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser

    swept = list(overrides)
    if "basic_sweeper" in str(OmegaConf.select(cfg, "hydra.sweeper._target_", default="")):
        params = OmegaConf.select(cfg, "hydra.sweeper.params", default=None) or {}
        swept = [f"{key}={value}" for key, value in params.items()] + swept
    parser = OverridesParser.create(config_loader=GlobalHydra.instance().config_loader())
    lists: dict[str, list[str]] = {}  # by key: the command line replaces a config's sweep
    for override in parser.parse_overrides(swept):
        key = override.get_key_element()
        if not override.is_sweep_override():
            lists[key] = [f"{key}={override.get_value_element_as_str()}"]
        elif override.is_discrete_sweep():
            lists[key] = [f"{key}={value}" for value in override.sweep_string_iterator()]
    return [list(job) for job in itertools.product(*lists.values())]


def _sweep_job_error(
    name: str,
    cfg: DictConfig,
    overrides: Sequence[str],
    check_job: Callable[[DictConfig], Any] | None,
) -> str | None:
    """The first job of the sweep that does not compose, or that ``check_job`` refuses, as one
    line, or None.

    Jobs that differ only in plain values (``seed=0,1,2``, ``k=10,40``) share one composition,
    with the values set on a copy. Every job is checked, so a bad combination of two swept
    values is found too, unless the sweep is bigger than ``MAX_CHECKED_JOBS`` jobs or
    ``MAX_CHECKED_COMPOSITIONS`` compositions: then each swept value is checked once, in a job
    with every other key at its first value (the sum of the values, not their product).
    """
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import OverrideType
    from hydra.core.utils import setup_globals

    product = sweep_jobs(cfg, overrides)
    first = product[0]
    values = [sorted({job[i] for job in product}) for i in range(len(first))]  # per position
    parser = OverridesParser.create()
    parsed = {text: parser.parse_override(text) for job in product for text in job}
    groups = set(cfg.hydra.runtime.choices)  # every group of the defaults tree

    def is_plain(text: str) -> bool:
        override = parsed[text]
        key = override.key_or_group
        return (
            override.type == OverrideType.CHANGE
            and not key.startswith("hydra")
            and (key not in groups)
        )

    def structure(job: Sequence[str]) -> tuple[str, ...]:
        return tuple(text for text in job if not is_plain(text))

    jobs = product
    if len(product) > MAX_CHECKED_JOBS or (
        len({structure(job) for job in product}) > MAX_CHECKED_COMPOSITIONS
    ):
        jobs = [first] + [
            first[:i] + [value] + first[i + 1 :]
            for i, options in enumerate(values)
            for value in options
            if value != first[i]
        ]
    setup_globals()  # the ${hydra:...} and ${now:...} resolvers, as Hydra registers them
    composed: dict[tuple[str, ...], tuple[DictConfig, list[str]]] = {}
    for job in jobs:
        job_cfg = _job_config(name, job, composed, structure(job), parsed)
        HydraConfig.instance().set_config(job_cfg)
        if check_job is None:
            continue
        try:
            check_job(job_cfg)
        except MacrolabError as error:
            which = " ".join(o for o, options in zip(job, values, strict=True) if len(options) > 1)
            return f"{which or ' '.join(job)}: {' '.join(str(error).split())}"
    return None


def _job_config(
    name: str,
    job: Sequence[str],
    composed: dict[tuple[str, ...], tuple[DictConfig, list[str]]],
    structure: tuple[str, ...],
    parsed: dict[str, Any],
) -> DictConfig:
    """One job's config: composed (once per structure), or a copy with its plain values set."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict, read_write
    from omegaconf.errors import OmegaConfBaseException

    from macrolab.errors import ConfigError

    if structure in composed:  # composing takes ~0.3 s: plain values set on a copy
        base, base_job = composed[structure]
        job_cfg = copy.deepcopy(base)
        with read_write(job_cfg), open_dict(job_cfg):
            for text, base_text in zip(job, base_job, strict=True):
                if text != base_text:
                    override = parsed[text]
                    try:  # the copy keeps the schema: a value of the wrong type is refused
                        OmegaConf.update(job_cfg, override.key_or_group, override.value())
                    except OmegaConfBaseException as error:
                        raise ConfigError(f"{text}: {_first_lines(str(error))}") from None
        return job_cfg
    job_cfg = _compose(name, job)
    HydraConfig.instance().set_config(job_cfg)  # so ${hydra:...} resolves as in the job
    with read_write(job_cfg.hydra), open_dict(job_cfg):  # Hydra sets it as a job starts
        job_cfg.hydra.runtime.output_dir = os.path.abspath(job_cfg.hydra.run.dir)
    composed[structure] = (job_cfg, list(job))
    return job_cfg


def _unknown_option(group: str, value: str, options: Sequence[str]) -> str:
    return f"{group}={value}: no config '{value}' in group '{group}'; available: " + ", ".join(
        options
    )


def _missing_config_error(error: Any, parsed: Sequence[Any]) -> str:
    missing = error.missing_cfg_file or ""
    options = list(error.options or [])
    group, _, value = missing.rpartition("/")
    if group and options:
        on_command_line = any(
            override.key_or_group == group and value in _values(override) for override in parsed
        )
        problem = _unknown_option(group, value, options)
        return problem if on_command_line else f"a config's defaults list: {problem}"
    return _first_lines(str(error))


def _values(override: Any) -> list[str]:
    """The option names an override selects (one, or each of a choice sweep)."""
    from hydra.core.override_parser.types import ValueType

    if override.value_type in (ValueType.SIMPLE_CHOICE_SWEEP, ValueType.CHOICE_SWEEP):
        return list(override.sweep_string_iterator())
    value = override.value()
    return [value] if isinstance(value, str) else []


def _composition_error(error: Exception) -> str:
    message = str(error)
    override = re.match(
        r"Could not override '([^']+)'\.\s*To append to your config use (\S+)", message
    )
    if override:
        key, suggestion = override.groups()
        cause = getattr(error.__cause__, "full_key", None) or ""
        if str(cause).startswith(key + "."):  # the key is there; its value adds entries to it
            entry = str(cause)[len(key) + 1 :]
            return (
                f"{key}: the config has this mapping but no entry {entry!r} in it; to add "
                f"entries, write +{suggestion} (or +{key}.{entry}=...)"
            )
        return f"{key}: no such key in the config (misspelt?); to add a new key, write {suggestion}"
    unknown = re.search(r"Key '([^']+)' not in '(\w+Schema)'", message)
    if unknown:  # a config file sets a key its component's schema has not (simulator.section)
        where = re.search(r"full_key: (\S+)", message)
        key = where.group(1) if where else unknown.group(1)
        return f"{key}: no such key in the config (misspelt, or not a key of this component)"
    merging = re.match(r"Error merging override (.+)", message)
    if merging and error.__cause__ is not None:
        reason = _first_lines(str(error.__cause__))
        return f"{merging.group(1)}: {reason}"
    if message.startswith("Ambiguous value for argument"):
        line = message.splitlines()[0].split("'", 1)[-1].rstrip("'")
        return (
            f"{line}: a comma-separated list is a sweep; add -m (--multirun) to run one job per "
            "value, or write key=[a,b] for a list"
        )
    return _first_lines(message)


def _parse_error(error: Any) -> str:
    reason = " ".join(str(error.message).split("\n")[0].split())
    return (
        f"cannot read the override {error.override!r}: {reason} (quote values with spaces or "
        "braces: 'key={a: 1}'; see https://hydra.cc/docs/advanced/override_grammar/basic/)"
    )


def _first_lines(message: str) -> str:
    """Hydra's message folded to one line, without its search-path listing."""
    kept = []
    for line in message.splitlines():
        if line.startswith("Config search path") or line.strip().startswith("full_key"):
            break
        if line.strip():
            kept.append(line.strip())
    return " ".join(kept)
