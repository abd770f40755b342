"""Make the hostile corpus (broken and hostile files for every loader) and check each is refused.

    python tests/hostile/make_corpus.py OUT_DIR     # writes OUT_DIR/<loader>/<case>.<ext>, checks

Every file is one case a red-team pass (issue 20) or a damaged disk produces: huge integers,
deep nesting, a gzip bomb, alias bombs, truncations, crafted checkpoints with the right
fingerprint and wrong contents, race ids past int32, a tracking store that is not one. Each must
be refused with one :class:`~macrolab.errors.MacrolabError` (the apps print it as one
``error:`` line and exit 2), never loaded, never a traceback. The files are made here, not kept
in git: ``tests/hostile/test_corpus.py`` runs this in CI and prints the tally.
"""

from __future__ import annotations

import gzip
import io
import json
import sqlite3
import sys
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "execution"))  # the corridor: a tiny real simulator

from corridor import Corridor, corridor_library  # noqa: E402

from macrolab.errors import MacrolabError  # noqa: E402

LIBRARY_HEAD = '{"format": "macrolab-macro-library", "schema_version": 1, '


def _library(primitives: str, extra: str = "") -> str:
    return LIBRARY_HEAD + extra + '"macros": [{"primitives": [' + primitives + "]}]}"


def library_cases() -> dict[str, bytes | str]:
    """Macro library files (JSON and YAML)."""
    laughs = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n"
        for a, b in zip("abcdefgh", "bcdefghi", strict=True)
    )
    return {
        "empty.json": "",
        "not_utf8.json": b"\xff\xfe\x00{",
        "int_401_digits.json": _library(f"[0, 0, 0, {'9' * 401}]"),
        "int_5001_digits.json": _library(f"[0, 0, 0, {'9' * 5001}]"),
        "brackets_200000.json": "[" * 200_000,
        "deep_metadata.json": LIBRARY_HEAD
        + '"metadata": '
        + '{"a": ' * 5000
        + "1"
        + "}" * 5000
        + ', "macros": []}',
        "nan.json": _library("[NaN, 0, 0, 100]"),
        "infinity_float.json": _library("[1e999, 0, 0, 100]"),
        "huge_float.json": _library("[0, 0, 0, 1e300]"),
        "truncated.json": _library("[0, 0, 0, 100]")[:-7],
        "top_level_list.json": "[1, 2, 3]",
        "duration_negative.json": _library("[0, 0, 0, -100]"),
        "duration_fraction.json": _library("[0, 0, 0, 10.5]"),
        "steer_out_of_range.json": _library("[5, 0, 0, 100]"),
        "string_value.json": _library('["left", 0, 0, 100]'),
        "primitives_not_list.json": LIBRARY_HEAD + '"macros": [{"primitives": "abc"}]}',
        "wrong_format.json": '{"format": "something-else", "schema_version": 1, "macros": []}',
        "int_5001_digits.yaml": "format: macrolab-macro-library\nschema_version: 1\nmacros:\n"
        f"  - primitives: [[0, 0, 0, {'9' * 5001}]]\n",
        "hex_20000_digits.yaml": "format: macrolab-macro-library\nschema_version: 1\nmacros:\n"
        f"  - primitives: [[0, 0, 0, 0x{'f' * 20000}]]\n",
        "brackets_200000.yaml": "[" * 200_000,
        "deep_block.yaml": "".join("  " * i + "-\n" for i in range(3000)),
        "alias_bomb.yaml": laughs,
        "self_reference.yaml": "&a [*a]\n",
        "python_tag.yaml": "!!python/object/apply:os.system ['echo pwned']\n",
    }


def demo_cases() -> dict[str, bytes | str]:
    """Demo files (``.csv.gz`` and ``.csv``)."""
    from macrolab.demonstrations.demofile import MAGIC

    meta = {"format": "macrolab-demo", "version": 1, "dt_ms": 20,
            "movement_names": ["steer", "accel", "brake"], "races": [{"n_ticks": 1}]}  # fmt: skip
    header = "race,t_ms,steer,accel,brake"

    def demo(metadata: Any, rows: str = "0,0,0,1,0\n", meta_text: str | None = None) -> str:
        text = json.dumps(metadata) if meta_text is None else meta_text
        return f"{MAGIC}\n# {text}\n{header}\n{rows}"

    valid = demo(meta).encode()
    bomb = zlib.compressobj(9, zlib.DEFLATED, 31)  # gzip framing
    chunk = b"0" * (1 << 20)
    bomb_bytes = bomb.compress(valid) + b"".join(bomb.compress(chunk) for _ in range(300))
    bomb_bytes += bomb.flush()

    def race_entry(**fields: Any) -> dict[str, Any]:
        return {**meta, "races": [{"n_ticks": 1, **fields}]}

    return {
        "empty.csv": "",
        "gzip_bomb_300MB.csv.gz": bomb_bytes,
        "gzip_truncated.csv.gz": gzip.compress(valid)[:-12],
        "gzip_garbage.csv.gz": b"\x1f\x8b" + bytes(range(256)),
        "deep_metadata.csv": demo(None, meta_text='{"a": ' * 100_000 + "1" + "}" * 100_000),
        "metadata_int_5001_digits.csv": demo(
            None, meta_text=json.dumps(meta)[:-1] + f', "seed": {"9" * 5001}}}'
        ),
        "metadata_n_ticks_huge.csv": demo(
            None, meta_text=json.dumps(meta).replace('"n_ticks": 1', f'"n_ticks": {"9" * 30}')
        ),  # fmt: skip
        "metadata_nan.csv": demo(None, meta_text=json.dumps(meta)[:-1] + ', "seed": NaN}'),
        "metadata_not_object.csv": demo([1, 2]),
        "start_not_mapping.csv": demo(race_entry(start=[1, 2])),
        "start_text_value.csv": demo(race_entry(start={"x": "left"})),
        "lap_times_text.csv": demo(race_entry(lap_times_s="fast")),
        "finished_text.csv": demo(race_entry(finished="yes")),
        "dt_huge.csv": demo({**meta, "dt_ms": 10**30}),
        "movement_names_repeated.csv": demo({**meta, "movement_names": ["steer", "steer"]}),
        "track_length_text.csv": demo({**meta, "track_length_m": "long"}),
        "race_id_2_31.csv": demo(meta, rows="2147483648,0,0,1,0\n"),
        "cell_not_a_number.csv": demo(meta, rows="0,0,abc,1,0\n"),
        "huge_cell.csv": demo(meta, rows=f"0,0,{'9' * 5001},1,0\n"),
        "wrong_magic.csv": "# something else\n",
        "version_2.csv": "# macrolab-demo 2\n",
        "not_utf8.csv": b"\xff\xfe\xfd",
    }


def primitive_csv_cases() -> dict[str, bytes | str]:
    """Primitive-action CSV files."""
    header = "race,steer,accel,brake,duration_ms\n"
    return {
        "empty.csv": "",
        "header_only.csv": header,
        "race_2_31.csv": header + "2147483648,0,0,0,100\n",
        "race_2_32_wraps_to_0.csv": header + "0,0,0,0,100\n4294967296,0,0,0,100\n",
        "race_1e20.csv": header + "1e20,0,0,0,100\n",
        "race_negative.csv": header + "-1,0,0,0,100\n",
        "race_huge_digits.csv": header + f"{'9' * 5001},0,0,0,100\n",
        "duration_nan.csv": header + "0,0,0,0,nan\n",
        "duration_2_40.csv": header + f"0,0,0,0,{2**40}\n",
        "steer_inf.csv": header + "0,inf,0,0,100\n",
        "missing_column.csv": "race,steer,accel,duration_ms\n0,0,0,100\n",
        "not_utf8.csv": b"\xff\xfe\xfd\n",
    }


def tracking_store_cases(scratch: Path) -> dict[str, bytes | str]:
    """SQLite tracking stores that are not whole: not a database, truncated, half-migrated."""
    from macrolab.experiment.tracking import create_sqlite_store, sqlite_uri

    real = scratch / "whole.db"
    if not real.exists():
        create_sqlite_store(sqlite_uri(real))
    whole = real.read_bytes()
    half_migrated = scratch / "half.db"
    half_migrated.unlink(missing_ok=True)
    half_migrated.write_bytes(whole)
    with sqlite3.connect(half_migrated) as connection:  # what an interrupted alembic leaves
        connection.execute("CREATE TABLE _alembic_tmp_endpoints (id INTEGER)")
    return {
        "not_a_database.db": "this is not a database\n" * 10,
        "truncated.db": whole[: len(whole) // 2],
        "half_migrated.db": half_migrated.read_bytes(),
        "other_sqlite.db": _other_sqlite(scratch),
    }


def _other_sqlite(scratch: Path) -> bytes:
    path = scratch / "other.db"
    path.unlink(missing_ok=True)
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE people (name TEXT)")
    return path.read_bytes()


# -- checkpoints: crafted from a real one, with the right fingerprint ------------------------

TRAINING = {"episodes": 20, "eval_every": 10, "checkpoint_every": 10, "max_episode_s": 2.0,
            "progress": False, "keep_checkpoint": True}  # fmt: skip  # the cases' base
MACROS = [[(0.5, 100)], [(-0.5, 100)], [(1.0, 60), (0.2, 40)], [(0.0, 200)]]


def train_corridor(out_dir: Path, resume: Path | None = None) -> Any:
    """A seconds-long real training run (the corridor), the base of the checkpoint cases."""
    from macrolab.execution.training import train

    return train(
        simulator=Corridor(goal=10.0),
        discretiser={"name": "grid", "features": {"position": {"low": 0, "high": 10, "bins": 10}}},
        reward={"name": "section_time", "off_track_penalty": 10.0},
        learner={
            "name": "monte_carlo",
            "epsilon_start": 0.5,
            "epsilon_end": 0.05,
            "epsilon_decay_episodes": 10,
        },  # fmt: skip
        training={**TRAINING, "resume": None if resume is None else str(resume)},
        library=corridor_library(MACROS),
        seed=3,
        out_dir=out_dir,
    )


def _npz(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    payload = {f"array__{k}": v for k, v in arrays.items()}
    payload["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(buffer, **payload)
    return buffer.getvalue()


def checkpoint_cases(base: Path) -> dict[str, bytes | str]:
    """Checkpoints: a real one (``base``) with one field made wrong at a time."""
    with np.load(base) as data:
        header = json.loads(bytes(data["header"]).decode())
        arrays = {k.removeprefix("array__"): data[k] for k in data.files if k != "header"}
    q, visits = arrays["q"], arrays["visits"]

    def variant(header_change: dict[str, Any] | None = None, **array_change: Any) -> bytes:
        new_header = {**header, **(header_change or {})}
        new_arrays = {**arrays}
        for name, value in array_change.items():
            if value is None:
                new_arrays.pop(name)
            else:
                new_arrays[name] = value
        return _npz({k: v for k, v in new_header.items() if v is not ...}, new_arrays)

    first_eval = dict(header["evaluations"][0])
    first_eval.pop("ticks")
    usage = arrays["curves__macro_usage"]
    zip_without_header = io.BytesIO()
    with zipfile.ZipFile(zip_without_header, "w") as archive:
        archive.writestr("array__q.npy", b"")
    pickled = io.BytesIO()
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    object_member = io.BytesIO()
    with zipfile.ZipFile(object_member, "w") as archive:
        archive.writestr("header.npy", pickled.getvalue())
    return {
        "zero_bytes.npz": b"",
        "random_bytes.npz": np.random.default_rng(0).bytes(4096),
        "truncated.npz": base.read_bytes()[: base.stat().st_size // 2],
        "zip_without_header.npz": zip_without_header.getvalue(),
        "pickled_header.npz": object_member.getvalue(),
        "header_not_json.npz": _npz_raw_header(b"\xff not json", arrays),
        "header_a_list.npz": _npz_raw_header(b"[1, 2]", arrays),
        "header_deep.npz": _npz_raw_header(b"[" * 100_000, arrays),
        "string_fingerprint.npz": variant({"fingerprint": "abc"}),
        "episode_negative.npz": variant({"episode": -5}),
        "episode_text.npz": variant({"episode": "abc"}),
        "episode_true.npz": variant({"episode": True}),
        "rng_state_text.npz": variant({"rng_state": "abc"}),
        "rng_state_other_generator.npz": variant(
            {"rng_state": {**header["rng_state"], "bit_generator": "MT19937"}}
        ),
        "rng_state_bad_numbers.npz": variant(
            {"rng_state": {**header["rng_state"], "state": {"state": "x", "inc": "y"}}}
        ),
        "q_wrong_shape.npz": variant(q=q[:, :2]),
        "q_all_nan.npz": variant(q=np.full_like(q, np.nan)),
        "q_missing.npz": variant(q=None),
        "visits_shape_1.npz": variant(visits=np.ones(1, visits.dtype)),
        "visits_shape_40.npz": variant(visits=np.ones(40, visits.dtype)),
        "visits_negative.npz": variant(visits=-np.ones_like(visits)),
        "visits_float.npz": variant(visits=visits.astype(np.float64) + 0.5),
        "macro_usage_wrong_shape.npz": variant(curves__macro_usage=usage[:, :1]),
        "curves_short.npz": variant(curves__ret=arrays["curves__ret"][:3]),
        "curves_missing.npz": variant(curves__ticks=None),
        "evaluation_missing_key.npz": variant({"evaluations": [first_eval]}),
        "evaluation_macro_out_of_range.npz": variant(
            {"evaluations": [{**header["evaluations"][0], "macros": [99]}]}
        ),
        "evaluations_not_list.npz": variant({"evaluations": {"a": 1}}),
    }


def _npz_raw_header(raw: bytes, arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    payload = {f"array__{k}": v for k, v in arrays.items()}
    payload["header"] = np.frombuffer(raw, dtype=np.uint8)
    np.savez(buffer, **payload)
    return buffer.getvalue()


# -- making and checking ----------------------------------------------------------------------


def make_corpus(out: Path) -> dict[str, list[Path]]:
    """Write every case under ``out/<loader>/``; return the files by loader."""
    scratch = out / "_scratch"
    scratch.mkdir(parents=True, exist_ok=True)
    base = scratch / "run" / "checkpoint.npz"
    if not base.exists():
        train_corridor(scratch / "run")
    groups = {
        "library": library_cases(),
        "demo": demo_cases(),
        "primitive_csv": primitive_csv_cases(),
        "checkpoint": checkpoint_cases(base),
        "tracking_store": tracking_store_cases(scratch),
    }
    files: dict[str, list[Path]] = {}
    for loader, cases in groups.items():
        folder = out / loader
        folder.mkdir(parents=True, exist_ok=True)
        for name, content in cases.items():
            path = folder / name
            data = content.encode() if isinstance(content, str) else content
            path.write_bytes(data)
            files.setdefault(loader, []).append(path)
    return files


def loaders(out: Path) -> dict[str, Callable[[Path], Any]]:
    """How each loader is called on a file, as the apps call it."""
    from macrolab.demonstrations.demofile import load_demo
    from macrolab.experiment.tracking import create_sqlite_store, sqlite_uri
    from macrolab.generation.library import MacroLibrary
    from macrolab.generation.primitive_csv import read_primitive_csv

    return {
        "library": MacroLibrary.load,
        "demo": load_demo,
        "primitive_csv": read_primitive_csv,
        "checkpoint": lambda path: train_corridor(out / "_scratch" / "resumed", resume=path),
        "tracking_store": lambda path: create_sqlite_store(sqlite_uri(path)),
    }


def check_corpus(out: Path, files: dict[str, list[Path]]) -> dict[str, dict[str, str]]:
    """Load every file; the outcome of each: ``refused: <message>``, ``LOADED`` or ``CRASH``."""
    outcomes: dict[str, dict[str, str]] = {}
    for loader, call in loaders(out).items():
        for path in files.get(loader, []):
            try:
                call(path)
                outcome = "LOADED"
            except MacrolabError as error:
                outcome = "refused: " + " ".join(str(error).split())
            except Exception as error:  # noqa: BLE001 - the point is to catch any of them
                outcome = f"CRASH {type(error).__name__}: {error}"[:300]
            outcomes.setdefault(loader, {})[path.name] = outcome
    return outcomes


def tally(outcomes: dict[str, dict[str, str]]) -> str:
    """One line per loader: files, refused in one line, loaded, crashed."""
    lines = []
    for loader, by_file in outcomes.items():
        refused = sum(o.startswith("refused") for o in by_file.values())
        crashed = [name for name, o in by_file.items() if o.startswith("CRASH")]
        loaded = [name for name, o in by_file.items() if o == "LOADED"]
        line = f"{loader:15s} {len(by_file):3d} files: {refused} refused in one line"
        line += f", {len(loaded)} loaded" + (f" ({', '.join(loaded)})" if loaded else "")
        line += f", {len(crashed)} crashed" + (f" ({', '.join(crashed)})" if crashed else "")
        lines.append(line)
    total = sum(len(by_file) for by_file in outcomes.values())
    refused = sum(o.startswith("refused") for f in outcomes.values() for o in f.values())
    lines.append(f"hostile corpus: {refused} of {total} files refused in one line")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    out = Path(argv[0]).absolute()
    files = make_corpus(out)
    outcomes = check_corpus(out, files)
    for loader, by_file in outcomes.items():
        for name, outcome in by_file.items():
            print(f"{loader}/{name}: {outcome[:160]}")
    print(tally(outcomes))
    return 0 if all(o.startswith("refused") for f in outcomes.values() for o in f.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
