"""The primitive-action CSV format, by its former name (docs/generation.md cites it).

It lives in :mod:`macrolab.primitive_csv`, next to :mod:`macrolab.primitives`, so that the
demonstrations (which write it) and the generation stage (which reads it) both import it from
below; import it from there.
"""

from macrolab.primitive_csv import (
    DURATION_COLUMN,
    RACE_COLUMN,
    read_primitive_csv,
    write_primitive_csv,
)

__all__ = ["DURATION_COLUMN", "RACE_COLUMN", "read_primitive_csv", "write_primitive_csv"]
