"""The human-defined macro library of the paper's comparison, reconstructed from its Table 1.

Table 1 of Sung & Cho gives twelve primitive actions on the driving device's scale (steer ``w``,
accelerator ``c``, brake ``b``; ``d`` in ms): ``w`` in {40, 50, 60} with ``c = 80, b = 40`` held
1,500, 1,000 or 500 ms (nine accelerating primitives, a1..a9) and ``w`` in {40, 50, 60} with
``c = 40, b = 80`` held 500 ms (three decelerating primitives, a10..a12). The 40 macros built from
them (28 accelerating, 12 decelerating; the paper's Table 2) are not in the text we have.

The reconstruction follows the convention of the macro-action literature the paper cites (a
macro repeats one primitive action) and the paper's counts, and avoids duplicates (two macros
with the same tick series would only waste an action):

* accelerating, for each steering value: total holds of 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0
  and 4.5 s, each made of the fewest repetitions of one Table 1 primitive (0.5 s = a7..a9 once,
  1.0 s = a4..a6 once, 1.5 s = a1..a3 once, 2.0 s = a4..a6 twice, 2.5 s = a7..a9 five times,
  3.0 s = a1..a3 twice, 3.5 s = a7..a9 seven times, 4.0 s = a4..a6 four times, 4.5 s = a1..a3
  three times): 27 macros; plus straight-ahead a2 four times (6.0 s) for the long straights: 28;
* decelerating: a10, a11, a12 repeated 1, 2, 3 and 4 times (0.5 to 2.0 s): 12.

The shipped file ``conf/macro_libraries/human_table1.yaml`` is this library written out (a test
keeps the two equal); edit the file, or point ``macros=file macros.path=...`` at your own.
Values convert from the device scale in :func:`macrolab.units.device_to_normalised` only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.files import atomic_write_text
from macrolab.generation.library import Macro, MacroLibrary
from macrolab.units import DRIVING_MOVEMENTS, device_to_normalised


@dataclass(frozen=True)
class TablePrimitive:
    """One row of the paper's Table 1 (device scale)."""

    name: str
    steer: float
    accel: float
    brake: float
    duration_ms: int

    @property
    def accelerating(self) -> bool:
        """True for the accelerator rows (a1..a9)."""
        return self.accel > self.brake


#: The paper's Table 1, verbatim.
TABLE_1: tuple[TablePrimitive, ...] = (
    TablePrimitive("a1", 40, 80, 40, 1500),
    TablePrimitive("a2", 50, 80, 40, 1500),
    TablePrimitive("a3", 60, 80, 40, 1500),
    TablePrimitive("a4", 40, 80, 40, 1000),
    TablePrimitive("a5", 50, 80, 40, 1000),
    TablePrimitive("a6", 60, 80, 40, 1000),
    TablePrimitive("a7", 40, 80, 40, 500),
    TablePrimitive("a8", 50, 80, 40, 500),
    TablePrimitive("a9", 60, 80, 40, 500),
    TablePrimitive("a10", 40, 40, 80, 500),
    TablePrimitive("a11", 50, 40, 80, 500),
    TablePrimitive("a12", 60, 40, 80, 500),
)

#: Accelerating macros per steering value: (total hold ms, primitive duration ms) pairs.
_ACCELERATING_HOLDS: tuple[tuple[int, int], ...] = (
    (500, 500),
    (1000, 1000),
    (1500, 1500),
    (2000, 1000),
    (2500, 500),
    (3000, 1500),
    (3500, 500),
    (4000, 1000),
    (4500, 1500),
)
_EXTRA_STRAIGHT = ("a2", 4)  # 6.0 s straight ahead, for the long straights
_DECELERATING_REPEATS = (1, 2, 3, 4)


@dataclass(frozen=True)
class HumanMacro:
    """One reconstructed macro: one Table 1 primitive repeated."""

    primitive: TablePrimitive
    repetitions: int

    @property
    def name(self) -> str:
        """``a7x5`` style name."""
        return f"{self.primitive.name}x{self.repetitions}"

    @property
    def kind(self) -> str:
        """``accelerating`` or ``decelerating``."""
        return "accelerating" if self.primitive.accelerating else "decelerating"

    @property
    def duration_ms(self) -> int:
        """Total hold."""
        return self.primitive.duration_ms * self.repetitions

    def movements(self) -> list[float]:
        """The primitive's movements in normalised units (steer, accel, brake)."""
        p = self.primitive
        return list(device_to_normalised(p.steer, p.accel, p.brake))


def _table(name: str) -> TablePrimitive:
    return next(p for p in TABLE_1 if p.name == name)


def table1_macros() -> list[HumanMacro]:
    """The 40 reconstructed macros: 28 accelerating, then 12 decelerating."""
    accelerating = [p for p in TABLE_1 if p.accelerating]
    macros: list[HumanMacro] = []
    for steer in (40, 50, 60):
        for total, unit in _ACCELERATING_HOLDS:
            primitive = next(p for p in accelerating if p.steer == steer and p.duration_ms == unit)
            macros.append(HumanMacro(primitive, total // unit))
    macros.append(HumanMacro(_table(_EXTRA_STRAIGHT[0]), _EXTRA_STRAIGHT[1]))
    for primitive in (p for p in TABLE_1 if not p.accelerating):
        for repeats in _DECELERATING_REPEATS:
            macros.append(HumanMacro(primitive, repeats))
    return macros


def table1_library() -> MacroLibrary:
    """The reconstruction as a :class:`MacroLibrary` (normalised units)."""
    macros = []
    for macro in table1_macros():
        p = macro.primitive
        movements = np.tile(np.asarray(macro.movements(), np.float32), (macro.repetitions, 1))
        macros.append(
            Macro(
                movements,
                np.full(macro.repetitions, p.duration_ms, np.int32),
                _provenance(macro),
                macro.name,
            )
        )
    return MacroLibrary(DRIVING_MOVEMENTS, macros, dict(_METADATA))


_METADATA = {
    "name": "human_table1",
    "description": (
        "Sung & Cho's 40 human-defined macros (28 accelerating, 12 decelerating), reconstructed "
        "from their Table 1: each macro repeats one Table 1 primitive "
        "(see macrolab.experiment.human_macros)"
    ),
    "reconstruction": True,
}


def _provenance(macro: HumanMacro) -> dict[str, Any]:
    return {
        "source": "human_table1",
        "kind": macro.kind,
        "table1_primitive": macro.primitive.name,
        "repetitions": macro.repetitions,
    }


def table1_yaml_text() -> str:
    """The reconstruction as a hand-editable library file, on the paper's device scale."""
    lines = [
        "# The paper's 40 human-defined macro-actions (Sung & Cho, Table 2), RECONSTRUCTED.",
        "#",
        "# Table 2 is not in the text we have; its Table 1 primitives are (device scale: steer w",
        "# 40..60 with 50 centred, accelerator c and brake b 50..100 with <= 50 released, d in ms).",
        "# Each macro repeats ONE Table 1 primitive (the macro-action convention the paper cites):",
        "#   accelerating (28): for each w in 40, 50, 60, holds of 0.5 .. 4.5 s in 0.5 s steps, each",
        "#     made of the fewest repetitions of a1..a9 (c=80, b=40), plus a2 x4 (6 s straight ahead);",
        "#   decelerating (12): a10..a12 (c=40, b=80, 500 ms) repeated 1..4 times.",
        "# Generated by `python -m macrolab.experiment.human_macros` (a test keeps them equal).",
        "# Edit freely, or use your own: macros=file macros.path=/path/to/library.yaml",
        "# Each primitive is [w, c, b, duration_ms].",
        "format: macrolab-macro-library",
        "schema_version: 1",
        "units: device",
        "movement_names: [steer, accel, brake]",
        "metadata:",
        f"  name: {_METADATA['name']}",
        f'  description: "{_METADATA["description"]}"',
        "  reconstruction: true",
        "macros:",
    ]
    kind = None
    for macro in table1_macros():
        if macro.kind != kind:
            kind = macro.kind
            lines.append(f"  # --- {kind} ---")
        p = macro.primitive
        row = f"[{p.steer:g}, {p.accel:g}, {p.brake:g}, {p.duration_ms}]"
        prov = _provenance(macro)
        lines += [
            f"  - name: {macro.name}  # {macro.duration_ms / 1000:g} s",
            "    primitives: [" + ", ".join([row] * macro.repetitions) + "]",
            "    provenance: {" + ", ".join(f"{key}: {value}" for key, value in prov.items()) + "}",
        ]
    return "\n".join(lines) + "\n"


def shipped_library_path() -> Path:
    """Where the package ships the reconstruction: ``conf/macro_libraries/human_table1.yaml``."""
    return Path(__file__).resolve().parent.parent / "conf" / "macro_libraries" / "human_table1.yaml"


if __name__ == "__main__":
    target = shipped_library_path()
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, table1_yaml_text())
    print(f"wrote {target}")
