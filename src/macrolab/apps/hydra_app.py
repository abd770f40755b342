"""The one way macrolab's command-line apps are made Hydra apps.

Every app composes from the configs shipped inside the package (``pkg://macrolab.conf``, which
the repository's top-level ``conf/`` links to), so it behaves the same from an editable install,
from a plain ``pip install .`` and from any working directory. User errors raised inside the
task end the run with one line (see :mod:`macrolab.errors`).

Mistakes on the command line itself (``distance=nope``, a misspelt key ``kk=3``, an override
Hydra cannot parse) are found before Hydra starts by :func:`command_line_error`, which composes
the config once exactly as Hydra is about to (same search path, plugins included, same
overrides) and turns Hydra's multi-line report into one line. It only reads configs: then Hydra
runs unchanged, with its own launchers, sweepers and multirun. Set ``HYDRA_FULL_ERROR=1`` to
skip it and see Hydra's own report.
"""

from __future__ import annotations

import contextlib
import copy
import os
import re
import sys
from collections.abc import Callable, Sequence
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
import macrolab.conf  # noqa: E402, F401 - its resolvers (``${macrolab.cwd:}``)


def hydra_app(
    config_name: str, *, check_job: Callable[[DictConfig], Any] | None = None
) -> Callable[[Callable[[DictConfig], Any]], Callable[..., Any]]:
    """Turn ``task(cfg)`` into a Hydra entry point composing ``conf/<config_name>.yaml``.

    ``check_job(cfg)``, if given, validates one job's composed config without doing its work
    (raising :class:`MacrolabError`); a multirun calls it on each swept value before the first
    job starts, so a bad value in the last job of a sweep stops the sweep at once.
    """

    def decorator(task: Callable[[DictConfig], Any]) -> Callable[..., Any]:
        def task_leaving_nothing_on_error(cfg: DictConfig) -> Any:
            try:
                return task(cfg)
            except Exception as error:
                if isinstance(error, MacrolabError) or environment_error(error) is not None:
                    remove_bookkeeping_only_run_dir()
                raise

        hydra_main = hydra.main(
            version_base=VERSION_BASE, config_path=CONFIG_PATH, config_name=config_name
        )(exit_on_user_error(task_leaving_nothing_on_error))

        def entry(cfg_passthrough: DictConfig | None = None) -> Any:
            import macrolab

            macrolab.started()
            try:
                _EXISTING_BEFORE_RUN.clear()
                if cfg_passthrough is None and _asks_for_help(sys.argv[1:]):
                    _share_one_config_repository()
                if cfg_passthrough is None:
                    problem = command_line_error(config_name, sys.argv[1:], check_job=check_job)
                    if problem is not None:
                        print(f"error: {mask_passwords(problem)}", file=sys.stderr, flush=True)
                        raise SystemExit(USER_ERROR_EXIT_CODE)
                return hydra_main(cfg_passthrough)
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


def _share_one_config_repository() -> None:
    """For ``--help`` only: Hydra lists the config groups with one ``get_group_options`` call
    per group and kind (about 150 here), each of which deep-copies the whole config repository
    first (45 ms each, 7 of the 9 s ``macrolab --help`` took). Listing only reads, so one copy
    serves them all. The process prints the help and exits; no job runs in it."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    original = ConfigLoaderImpl._parse_overrides_and_create_caching_repo
    if getattr(original, "_macrolab_shared", False):
        return
    made: dict[tuple[Any, ...], Any] = {}

    def shared(self: Any, config_name: str | None, overrides: list[str]) -> Any:
        key = (id(self), config_name, tuple(overrides))
        if key not in made:
            made[key] = original(self, config_name, overrides)
        return made[key]

    shared._macrolab_shared = True  # type: ignore[attr-defined]
    ConfigLoaderImpl._parse_overrides_and_create_caching_repo = shared  # type: ignore[method-assign]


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

    None also when the command line is not a plain run or multirun (``--help``, ``--info``,
    ``--config-path``, ...) or when composing fails for a reason that is not the user's
    overrides: Hydra then reports it as it always does.
    """
    if os.environ.get("HYDRA_FULL_ERROR") == "1":
        return None
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.utils import create_config_search_path, get_args_parser
    from hydra.core.config_search_path import SearchPathQuery
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.utils import JobRuntime
    from hydra.errors import (
        ConfigCompositionException,
        MissingConfigException,
        OverrideParseException,
    )
    from hydra.types import RunMode

    try:
        args = get_args_parser().parse_args(list(argv))
    except SystemExit:
        return None  # argparse has reported it (and Hydra will again)
    if (
        args.help
        or args.hydra_help
        or args.info
        or args.shell_completion
        or args.config_path
        or args.experimental_rerun
    ):
        return None
    name = args.config_name or config_name
    overrides = list(args.overrides)
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except OverrideParseException as error:
        return _parse_error(error)
    search_path = create_config_search_path(CONFIG_PATH)
    if args.config_dir is not None:
        config_dir = os.path.abspath(args.config_dir)
        if not os.path.isdir(config_dir):
            return f"--config-dir {args.config_dir}: no such folder ({config_dir})"
        # as Hydra adds it: before the structured-config schema source
        search_path.prepend(
            provider="command-line",
            path=f"file://{config_dir}",
            anchor=SearchPathQuery(provider="schema"),
        )
    try:
        loader = ConfigLoaderImpl(config_search_path=search_path)
        if "name" not in JobRuntime.instance().conf:
            JobRuntime.instance().set("name", name)
        cfg = None
        if not args.multirun and not any(o.is_sweep_override() for o in parsed):
            # composed once, as the run will be (a plain run composed it twice, 0.3-3 s each)
            with contextlib.suppress(Exception):  # a multirun config may leave a group to its sweep
                cfg = loader.load_configuration(name, overrides, run_mode=RunMode.RUN)
            if cfg is not None and cfg.hydra.mode != RunMode.MULTIRUN:
                return _run_folder_error(cfg, multirun=False)
        if cfg is None:
            cfg = loader.load_configuration(
                name, overrides, run_mode=RunMode.MULTIRUN, validate_sweep_overrides=False
            )
        if args.multirun or cfg.hydra.mode == RunMode.MULTIRUN:
            # Hydra composes each job later; the groups swept over are checked here
            problem = _sweep_option_error(loader, parsed)
            if problem is None and check_job is not None:
                problem = _sweep_job_error(loader, name, cfg, overrides, check_job)
            return problem or _run_folder_error(cfg, multirun=True)
        cfg = loader.load_configuration(name, overrides, run_mode=RunMode.RUN)
        return _run_folder_error(cfg, multirun=False)
    except MissingConfigException as error:
        return _missing_config_error(error, parsed)
    except ConfigCompositionException as error:
        return _composition_error(error)
    except Exception as error:  # noqa: BLE001 - not a command-line mistake: Hydra reports it
        return _yaml_error(error)
    return None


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


def _sweep_job_error(
    loader: Any,
    name: str,
    cfg: DictConfig,
    overrides: Sequence[str],
    check_job: Callable[[DictConfig], Any],
) -> str | None:
    """The first job of the sweep whose config ``check_job`` refuses, as one line, or None.

    The sweep is Hydra's basic sweeper's (``hydra.sweeper.params`` and the command line). Jobs
    that differ only in plain values (``seed=0,1,2``, ``k=10,40``) share one composition, with
    the values set on a copy. Every job is checked, so a bad combination of two swept values is
    found too, unless the sweep is bigger than ``MAX_CHECKED_JOBS`` jobs or
    ``MAX_CHECKED_COMPOSITIONS`` compositions: then each swept value is checked once, in a job
    with every other key at its first value (the sum of the values, not their product).
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import OverrideType
    from hydra.core.utils import setup_globals
    from hydra.types import RunMode
    from omegaconf import open_dict, read_write

    if "basic_sweeper" not in str(OmegaConf.select(cfg, "hydra.sweeper._target_", default="")):
        return None  # another sweeper (optuna, ...) chooses its jobs as it goes
    params = OmegaConf.select(cfg, "hydra.sweeper.params", default=None) or {}
    swept = [f"{key}={value}" for key, value in params.items()] + list(overrides)
    parser = OverridesParser.create()
    (product,) = BasicSweeper.split_arguments(parser.parse_overrides(swept), None)
    first = product[0]
    values = [sorted({job[i] for job in product}) for i in range(len(first))]  # per position
    parsed = {text: parser.parse_override(text) for job in product for text in job}

    def is_plain(text: str) -> bool:
        override = parsed[text]
        return (
            override.type == OverrideType.CHANGE
            and not override.key_or_group.startswith("hydra")
            and not loader.repository.group_exists(override.key_or_group)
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
        if structure(job) in composed:  # composing takes ~0.3 s: plain values set on a copy
            base, base_job = composed[structure(job)]
            job_cfg = copy.deepcopy(base)
            with read_write(job_cfg), open_dict(job_cfg):
                for text, base_text in zip(job, base_job, strict=True):
                    if text != base_text:
                        override = parsed[text]
                        OmegaConf.update(
                            job_cfg, override.key_or_group, override.value(), merge=False
                        )
        else:
            job_cfg = loader.load_configuration(name, list(job), run_mode=RunMode.RUN)
            HydraConfig.instance().set_config(job_cfg)  # so ${hydra:...} resolves as in the job
            with read_write(job_cfg.hydra), open_dict(job_cfg):  # Hydra sets it as a job starts
                job_cfg.hydra.runtime.output_dir = os.path.abspath(job_cfg.hydra.run.dir)
            composed[structure(job)] = (job_cfg, list(job))
        HydraConfig.instance().set_config(job_cfg)
        try:
            check_job(job_cfg)
        except MacrolabError as error:
            which = " ".join(o for o, options in zip(job, values, strict=True) if len(options) > 1)
            return f"{which or ' '.join(job)}: {' '.join(str(error).split())}"
    return None


def _sweep_option_error(loader: Any, parsed: Sequence[Any]) -> str | None:
    """A swept group option that does not exist (``-m distance=diff,nope``), or None."""
    from hydra.core.object_type import ObjectType
    from hydra.core.override_parser.types import ValueType

    repository = loader.repository
    for override in parsed:
        group = override.key_or_group
        if override.is_delete() or override.is_hydra_override():
            continue
        if override.value_type not in (ValueType.SIMPLE_CHOICE_SWEEP, ValueType.CHOICE_SWEEP):
            continue
        if not repository.group_exists(group):
            continue
        options = repository.get_group_options(group, results_filter=ObjectType.CONFIG)
        for value in override.sweep_string_iterator():
            if value not in options and value != "null":
                return _unknown_option(group, value, options)
    return None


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
    merging = re.match(r"Error merging override (\S+)", message)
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
