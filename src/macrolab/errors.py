"""User-facing errors: one clear line, no traceback.

Anything a user can cause (a bad file, an unknown component name, a wrong config key or value)
raises :class:`MacrolabError` or a subclass. The command-line apps catch it through
:func:`exit_on_user_error`, print ``error: <message>`` on one line to stderr and exit with
status 2. So do errors of the machine or a service the user can fix (a folder that cannot be
written, an MLflow URI or filter that is refused: :func:`environment_error`). Every other
exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import errno
import functools
import re
import sys
from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")

USER_ERROR_EXIT_CODE = 2
_LONG_TOKEN = re.compile(r"(\S{60})\S{140,}")
_DISK_FULL = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT})  # as macrolab.files has it


class MacrolabError(Exception):
    """A mistake in the user's input: printed as one line, without a traceback."""


class ConfigError(MacrolabError):
    """A composed configuration has a wrong key, a missing value or a value out of range."""


class DataFileError(MacrolabError):
    """A data file (primitive CSV, demo, macro library, track, checkpoint) cannot be used.

    The message names the file and, where it applies, the row or field.
    """

    def __init__(self, path: object, problem: str, *, row: int | None = None) -> None:
        where = f"{path}" if row is None else f"{path}, row {row}"
        problem = _LONG_TOKEN.sub(r"\1...", problem)  # a 5,000-digit cell, shown in 60
        super().__init__(f"{where}: {problem}")
        self.path = path
        self.row = row
        self.problem = problem


class UnknownComponentError(MacrolabError):
    """A component name that no registry (built-in or plugin) provides."""


def environment_error(error: BaseException) -> MacrolabError | None:
    """An error of the machine or a service, not of macrolab, as a one-line user error.

    A folder that cannot be written (``OSError`` naming a file), or an MLflow store or server
    that refuses a URI or a filter: the user can fix these, so they get one line, not a
    traceback. None for anything else, which is a bug and keeps its traceback.
    """
    if isinstance(error, OSError) and error.errno in _DISK_FULL:
        where = f" writing {error.filename}" if error.filename is not None else ""
        if error.errno == errno.EFBIG:
            return MacrolabError(
                f"file size limit reached{where} (EFBIG: ulimit -f, or the file system's largest file)"
            )
        return MacrolabError(f"no space left on device{where}")
    if isinstance(error, OSError) and error.filename is not None:
        target = f"{error.filename} -> {error.filename2}" if error.filename2 else error.filename
        return DataFileError(target, error.strerror or type(error).__name__)
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    first = (lines[0] if lines else type(error).__name__)[:300]
    package = type(error).__module__.split(".")[0]
    if package == "mlflow":
        return MacrolabError(f"MLflow: {first}")
    if package in ("requests", "urllib3"):
        return MacrolabError(f"cannot reach the tracking server: {first}")
    return None


_PASSWORD_IN_URI = re.compile(r"(\b[a-zA-Z][a-zA-Z0-9+.-]*://[^/\s:@]*):[^@/\s]+@")


def mask_passwords(text: str) -> str:
    """``text`` with the password of every ``scheme://user:password@host`` shown as ``***``."""
    return _PASSWORD_IN_URI.sub(r"\1:***@", text)


def user_error_message(error: MacrolabError) -> str:
    """The one line printed for a user error (newlines folded so it stays one line; passwords
    in URIs masked)."""
    return "error: " + mask_passwords(" ".join(str(error).split()))


def exit_on_user_error(func: Callable[P, R]) -> Callable[P, R]:
    """Wrap an entry point so a :class:`MacrolabError` ends the process with one line.

    ``SystemExit`` is used rather than a return value so the wrapper also works inside a
    ``@hydra.main`` task function: Hydra catches ``Exception`` (and would print a traceback
    hint) but lets ``SystemExit`` through.
    """

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return func(*args, **kwargs)
        except Exception as error:
            user_error = error if isinstance(error, MacrolabError) else environment_error(error)
            if user_error is None:
                raise
            print(user_error_message(user_error), file=sys.stderr, flush=True)
            raise SystemExit(USER_ERROR_EXIT_CODE) from None

    return wrapper
