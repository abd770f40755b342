"""Where TORCS and the macrolab_scr robot live on this machine, and what is missing.

Debian's ``torcs`` package puts the binary and its modules under ``/usr/lib/<multiarch>/torcs``
and the data under ``/usr/share/games/torcs``; ``MACROLAB_TORCS_LIB_DIR`` and
``MACROLAB_TORCS_DATA_DIR`` point elsewhere (a TORCS built from source, say). The robot is
``drivers/macrolab_scr/macrolab_scr.so`` in the lib folder, with its ``macrolab_scr.xml`` in the
data folder's ``drivers/macrolab_scr/`` (``macrolab-torcs setup`` builds and installs both).
"""

from __future__ import annotations

import glob
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from macrolab.errors import MacrolabError

#: The robot module's name (its folder, .so and .xml under TORCS's ``drivers/``).
ROBOT_NAME = "macrolab_scr"
#: The TORCS release the robot is written against (its robot interface and race engine).
TORCS_VERSION = "1.3.7"
#: Where ``macrolab-torcs setup`` keeps the TORCS headers and the robot's build.
BUILD_DIR = Path(os.environ.get("MACROLAB_TORCS_BUILD_DIR", "/usr/local/share/macrolab-torcs"))

_LIB_CANDIDATES = ("/usr/lib/*/torcs", "/usr/lib/torcs", "/usr/local/lib/torcs")
_DATA_CANDIDATES = ("/usr/share/games/torcs", "/usr/local/share/games/torcs")


class TorcsMissing(MacrolabError):
    """TORCS, its data, the robot or a tool is not where macrolab-torcs looks: one line."""


@dataclass(frozen=True)
class Installation:
    """The folders of one TORCS installation."""

    lib_dir: Path
    data_dir: Path

    @property
    def binary(self) -> Path:
        """``torcs-bin``: the simulator itself (``torcs`` is a shell wrapper that does not exec)."""
        return self.lib_dir / "torcs-bin"

    @property
    def shared_lib_dir(self) -> Path:
        """TORCS's own libraries (robottools, tgf, ...): the robot links against them."""
        return self.lib_dir / "lib"

    @property
    def robot_so(self) -> Path:
        return self.lib_dir / "drivers" / ROBOT_NAME / f"{ROBOT_NAME}.so"

    @property
    def robot_xml(self) -> Path:
        return self.data_dir / "drivers" / ROBOT_NAME / f"{ROBOT_NAME}.xml"

    def tracks(self) -> dict[str, str]:
        """Every track of the data folder: ``{name: category}``."""
        found: dict[str, str] = {}
        for xml in sorted((self.data_dir / "tracks").glob("*/*/*.xml")):
            if xml.stem == xml.parent.name:
                found.setdefault(xml.stem, xml.parent.parent.name)
        return found

    def track_xml(self, name: str, category: str | None = None) -> Path:
        """The XML file of TORCS track ``name`` (its category found when not given)."""
        tracks = self.tracks()
        if category is None:
            if name not in tracks:
                known = ", ".join(sorted(tracks)) or "none"
                raise TorcsMissing(
                    f"TORCS has no track {name!r} under {self.data_dir / 'tracks'}; tracks: {known}"
                )
            category = tracks[name]
        path = self.data_dir / "tracks" / category / name / f"{name}.xml"
        if not path.is_file():
            raise TorcsMissing(f"TORCS track {category}/{name} not found: {path} does not exist")
        return path

    def car_xml(self, car: str) -> Path:
        """The XML file of TORCS car ``car``."""
        path = self.data_dir / "cars" / car / f"{car}.xml"
        if not path.is_file():
            cars = sorted(p.name for p in (self.data_dir / "cars").iterdir() if p.is_dir())
            raise TorcsMissing(
                f"TORCS has no car {car!r} ({path} missing); cars: {', '.join(cars)}"
            )
        return path


def _first_dir(env_var: str, candidates: tuple[str, ...], marker: str) -> Path | None:
    override = os.environ.get(env_var)
    if override:
        return Path(override)
    for pattern in candidates:
        for hit in sorted(glob.glob(pattern)):
            if (Path(hit) / marker).exists():
                return Path(hit)
    return None


def find_installation(*, need_robot: bool = True) -> Installation:
    """The TORCS installation, checked; raises :class:`TorcsMissing` naming what is missing."""
    lib_dir = _first_dir("MACROLAB_TORCS_LIB_DIR", _LIB_CANDIDATES, "torcs-bin")
    if lib_dir is None or not (lib_dir / "torcs-bin").is_file():
        raise TorcsMissing(
            "TORCS is not installed: no torcs-bin under /usr/lib/*/torcs "
            "(run `macrolab-torcs setup` as root, or set MACROLAB_TORCS_LIB_DIR)"
        )
    data_dir = _first_dir("MACROLAB_TORCS_DATA_DIR", _DATA_CANDIDATES, "tracks")
    if data_dir is None or not (data_dir / "tracks").is_dir():
        raise TorcsMissing(
            "TORCS's data (package torcs-data) is not installed: no /usr/share/games/torcs/tracks "
            "(run `macrolab-torcs setup` as root, or set MACROLAB_TORCS_DATA_DIR)"
        )
    installation = Installation(lib_dir, data_dir)
    if need_robot:
        for path in (installation.robot_so, installation.robot_xml):
            if not path.is_file():
                raise TorcsMissing(
                    f"the {ROBOT_NAME} robot is not installed: {path} is missing "
                    "(run `macrolab-torcs setup` as root)"
                )
    if shutil.which("stdbuf") is None:
        raise TorcsMissing("stdbuf (coreutils) is not on PATH; TORCS's log needs it")
    return installation


def robot_source_dir() -> Path:
    """The robot's C++ source and XML, shipped inside this package."""
    return Path(__file__).resolve().parent / "robot"
