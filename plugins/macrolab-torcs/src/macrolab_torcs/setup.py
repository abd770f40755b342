"""``macrolab-torcs setup``: TORCS 1.3.7, its headers and the macrolab_scr robot, in one command.

On Debian or Ubuntu, as root, idempotent (a step already done is skipped):

1. the packages ``torcs``, ``torcs-data``, ``libplib-dev`` (``car.h`` includes ``plib/sg.h``)
   and ``g++``, by ``apt-get install``;
2. TORCS's headers, which no binary package ships: a ``deb-src`` entry for the distribution's
   main archive, ``apt-get source --download-only torcs``, and from the orig tarball only
   ``src/interfaces/*.h``, ``libs/tgf/tgf.h``, ``libs/robottools/robottools.h``,
   ``linux/osspec.h`` and ``libs/math/*.h`` (Debian's patches change no header), kept in
   :data:`~macrolab_torcs.installation.BUILD_DIR` ``/include``; the download is deleted;
3. the robot, built with g++ against those headers and TORCS's own ``-lrobottools -ltgf``,
   installed as ``drivers/macrolab_scr/macrolab_scr.so`` (lib folder) and ``.xml`` (data
   folder); rebuilt when its source changes;
4. a check drive: a few hundred decision ticks, a restart, and the process gone after close.

Where the machine cannot do a step it stops with one line naming what is missing.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from macrolab_torcs.installation import (
    BUILD_DIR,
    ROBOT_NAME,
    TORCS_VERSION,
    Installation,
    TorcsMissing,
    find_installation,
    robot_source_dir,
)

PACKAGES = ("torcs", "torcs-data", "libplib-dev", "g++")
SOURCES_FILE = Path("/etc/apt/sources.list.d/macrolab-torcs-src.sources")
#: The headers the robot needs, as paths inside the orig tarball's ``src/`` folder.
HEADER_PATTERNS = (
    r"src/interfaces/[^/]+\.h",
    r"src/libs/tgf/tgf\.h",
    r"src/libs/robottools/robottools\.h",
    r"src/linux/osspec\.h",
    r"src/libs/math/[^/]+\.h",
)
REQUIRED_HEADERS = ("car.h", "robot.h", "raceman.h", "track.h", "tgf.h", "robottools.h")

Say = Callable[[str], None]


def _run(command: list[str], what: str, **kwargs) -> subprocess.CompletedProcess:
    try:
        result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    except FileNotFoundError:
        raise TorcsMissing(f"{what}: {command[0]} is not installed") from None
    if result.returncode != 0:
        lines = [line for line in (result.stderr or result.stdout).splitlines() if line.strip()]
        raise TorcsMissing(f"{what} failed: {lines[-1] if lines else f'exit {result.returncode}'}")
    return result


def _is_root() -> bool:
    return os.geteuid() == 0


def _need_root(what: str) -> None:
    if not _is_root():
        raise TorcsMissing(f"{what} needs root: run `sudo macrolab-torcs setup`")


def _need_apt() -> None:
    if shutil.which("apt-get") is None or shutil.which("dpkg-query") is None:
        raise TorcsMissing(
            "macrolab-torcs setup installs TORCS on Debian or Ubuntu (apt-get); on this system "
            "install TORCS 1.3.7 and build the robot by hand (docs/torcs.md)"
        )


def installed_version(package: str) -> str | None:
    """The installed version of a Debian package, or None."""
    if shutil.which("dpkg-query") is None:
        return None
    result = subprocess.run(
        ["dpkg-query", "-W", "-f=${Status}\t${Version}", package], capture_output=True, text=True
    )
    if result.returncode != 0 or "install ok installed" not in result.stdout:
        return None
    return result.stdout.split("\t", 1)[1]


def install_packages(say: Say) -> None:
    """Step 1: apt-get install what is missing."""
    missing = [p for p in PACKAGES if installed_version(p) is None]
    if not missing:
        say(f"packages: {', '.join(PACKAGES)} installed")
        return
    _need_apt()
    _need_root(f"installing {', '.join(missing)}")
    say(f"packages: apt-get install {' '.join(missing)} (torcs-data is about 340 MB)")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    _run(["apt-get", "update", "-q"], "apt-get update", env=env)
    _run(
        ["apt-get", "install", "-y", "-q", *missing],
        f"apt-get install {' '.join(missing)}",
        env=env,
    )
    version = installed_version("torcs") or "?"
    if not version.startswith(TORCS_VERSION):
        say(f"warning: torcs {version} installed; the robot is written for {TORCS_VERSION}")


def _main_archive() -> tuple[str, str]:
    """``(URI, suite)`` of the distribution's main archive, from apt's own source lists."""
    lists = sorted(Path("/etc/apt/sources.list.d").glob("*.sources"))
    for path in lists:
        if path == SOURCES_FILE:
            continue
        for stanza in path.read_text(errors="replace").split("\n\n"):
            fields = dict(
                (key.strip().lower(), value.strip())
                for key, _, value in (line.partition(":") for line in stanza.splitlines())
                if value and not key.startswith("#")
            )
            if (
                "deb" in fields.get("types", "").split()
                and "main" in fields.get("components", "").split()
            ):
                suites = fields.get("suites", "").split()
                if fields.get("uris") and suites:
                    return fields["uris"].split()[0], suites[0]
    legacy = Path("/etc/apt/sources.list")
    if legacy.is_file():
        for line in legacy.read_text(errors="replace").splitlines():
            parts = line.split()
            if len(parts) >= 4 and parts[0] == "deb" and "main" in parts[3:]:
                uri = next(p for p in parts[1:] if not p.startswith("["))
                return uri, parts[parts.index(uri) + 1]
    raise TorcsMissing(
        "no Debian/Ubuntu main archive in /etc/apt/sources.list*; cannot add a deb-src entry "
        "for TORCS's headers"
    )


def install_headers(say: Say, include_dir: Path) -> None:
    """Step 2: TORCS's headers from its source package (only the headers are kept)."""
    if (
        all((include_dir / name).is_file() for name in REQUIRED_HEADERS)
        and (include_dir / "tmath" / "linalg_t.h").is_file()
    ):
        say(f"headers: in {include_dir}")
        return
    _need_apt()
    _need_root("getting TORCS's headers (apt-get source)")
    if not SOURCES_FILE.exists():
        uri, suite = _main_archive()
        keyring = "/usr/share/keyrings/debian-archive-keyring.gpg"
        if not Path(keyring).is_file():
            keyring = "/usr/share/keyrings/ubuntu-archive-keyring.gpg"
        SOURCES_FILE.write_text(
            f"Types: deb-src\nURIs: {uri}\nSuites: {suite}\nComponents: main\n"
            f"Signed-By: {keyring}\n"
        )
        say(f"headers: added {SOURCES_FILE} (deb-src {uri} {suite} main)")
    _run(["apt-get", "update", "-q"], "apt-get update (deb-src)")
    with tempfile.TemporaryDirectory(prefix="macrolab-torcs-src-") as tmp:
        say("headers: apt-get source --download-only torcs (the orig tarball is about 394 MB)")
        _run(
            ["apt-get", "source", "--download-only", "-q", "torcs"], "apt-get source torcs", cwd=tmp
        )
        tarballs = sorted(Path(tmp).glob("torcs_*.orig.tar.*"))
        if not tarballs:
            raise TorcsMissing(f"apt-get source torcs gave no orig tarball in {tmp}")
        pattern = re.compile(r"^[^/]+/(" + "|".join(HEADER_PATTERNS) + r")$")
        staging = include_dir.with_name(include_dir.name + ".new")
        shutil.rmtree(staging, ignore_errors=True)
        (staging / "tmath").mkdir(parents=True)
        say(f"headers: extracting from {tarballs[0].name}")
        with tarfile.open(tarballs[0]) as archive:
            for member in archive:
                match = pattern.match(member.name)
                if not match or not member.isfile():
                    continue
                inner = match.group(1)
                target = staging / "tmath" if inner.startswith("src/libs/math/") else staging
                source = archive.extractfile(member)
                assert source is not None
                (target / Path(inner).name).write_bytes(source.read())
        missing = [name for name in REQUIRED_HEADERS if not (staging / name).is_file()]
        if missing:
            raise TorcsMissing(f"the TORCS source tarball lacks headers: {', '.join(missing)}")
        shutil.rmtree(include_dir, ignore_errors=True)
        staging.rename(include_dir)


def _source_digest() -> str:
    source = robot_source_dir()
    digest = hashlib.sha256()
    for name in (f"{ROBOT_NAME}.cpp", f"{ROBOT_NAME}.xml"):
        digest.update((source / name).read_bytes())
    return digest.hexdigest()


def build_robot(include_dir: Path, out_dir: Path, installation: Installation) -> Path:
    """Compile the robot module; returns the .so (in ``out_dir``)."""
    if shutil.which("g++") is None:
        raise TorcsMissing("g++ is not installed (apt-get install g++)")
    if not Path("/usr/include/plib/sg.h").is_file():
        raise TorcsMissing("plib's headers are missing: /usr/include/plib/sg.h (libplib-dev)")
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{ROBOT_NAME}.so"
    lib = installation.shared_lib_dir
    _run(
        [
            "g++",
            "-O2",
            "-fPIC",
            "-shared",
            "-Wall",
            f"-I{include_dir}",
            "-o",
            str(target),
            str(robot_source_dir() / f"{ROBOT_NAME}.cpp"),
            f"-L{lib}",
            "-lrobottools",
            "-ltgf",
            "-ldl",
            "-Wl,-z,nodelete",  # keep the socket across TORCS's unload/reload of robots
            f"-Wl,-rpath,{lib}",
        ],
        "building the robot (g++)",
    )
    return target


def install_robot(say: Say, include_dir: Path, *, force: bool = False) -> None:
    """Step 3: build and install drivers/macrolab_scr/{macrolab_scr.so, macrolab_scr.xml}."""
    installation = find_installation(need_robot=False)
    digest = _source_digest()
    stamp = installation.robot_so.with_suffix(".sha256")
    if (
        not force
        and installation.robot_so.is_file()
        and installation.robot_xml.is_file()
        and stamp.is_file()
        and stamp.read_text().strip() == digest
    ):
        say(f"robot: {installation.robot_so} is up to date")
        return
    _need_root(f"installing the robot into {installation.robot_so.parent}")
    built = build_robot(include_dir, BUILD_DIR / "build", installation)
    installation.robot_so.parent.mkdir(parents=True, exist_ok=True)
    installation.robot_xml.parent.mkdir(parents=True, exist_ok=True)
    temporary = installation.robot_so.with_suffix(".so.new")
    shutil.copyfile(built, temporary)
    temporary.chmod(0o755)
    temporary.replace(installation.robot_so)  # atomic: a running TORCS keeps its old copy
    shutil.copyfile(robot_source_dir() / f"{ROBOT_NAME}.xml", installation.robot_xml)
    stamp.write_text(digest + "\n")
    say(f"robot: built and installed {installation.robot_so} and {installation.robot_xml}")


def check_drive(say: Say, ticks: int = 300) -> float:
    """Step 4: a short drive on E-Track 5, a restart, and no process left; returns ticks/s."""
    from macrolab_torcs.process import TorcsProcess

    started = time.perf_counter()
    torcs = TorcsProcess("e-track-5")
    try:
        first = torcs.start()
        pid = torcs.pid
        t0 = time.perf_counter()
        state = first
        for _ in range(ticks):
            state = torcs.step(0.0, 1.0, 0.0)
        rate = ticks / (time.perf_counter() - t0)
        if not state["distRaced"] > first["distRaced"] + 10:
            raise TorcsMissing("check drive: the car did not move under full throttle")
        again = torcs.restart()
        if abs(again["distFromStart"] - first["distFromStart"]) > 1e-3:
            raise TorcsMissing("check drive: the restarted race did not start where the first did")
        info = torcs.track_info()
    finally:
        torcs.close()
    if pid is not None and Path(f"/proc/{pid}").exists():
        status = Path(f"/proc/{pid}/status").read_text(errors="replace")
        if "zombie" not in status:
            raise TorcsMissing(f"check drive: TORCS (pid {pid}) is still running after close")
    say(
        f"check drive: ok ({ticks} ticks at {rate:,.0f} ticks/s, restart ok, e-track-5 is "
        f"{info.length_m:.2f} m in {len(info.segments)} TORCS segments; "
        f"{time.perf_counter() - started:.1f} s)"
    )
    return rate


def setup(*, check: bool = True, force: bool = False, say: Say = print) -> None:
    """All four steps, each skipped when already done."""
    install_packages(say)
    include_dir = BUILD_DIR / "include"
    robot_ready = False
    try:
        installation = find_installation(need_robot=True)
        stamp = installation.robot_so.with_suffix(".sha256")
        robot_ready = stamp.is_file() and stamp.read_text().strip() == _source_digest()
    except TorcsMissing:
        pass
    if force or not robot_ready:
        install_headers(say, include_dir)
    install_robot(say, include_dir, force=force)
    if check:
        check_drive(say)
