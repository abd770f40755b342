"""``macrolab-components``: list every registered component by kind, with its provider."""

from __future__ import annotations

import argparse
import sys

from macrolab import registry
from macrolab.errors import exit_on_user_error


@exit_on_user_error
def main(argv: list[str] | None = None) -> int:
    """Print the registered components, grouped by kind (``--kind`` narrows to one)."""
    parser = argparse.ArgumentParser(prog="macrolab-components", description=__doc__)
    parser.add_argument("--kind", choices=registry.KINDS, help="only this kind")
    args = parser.parse_args(argv)
    kinds = [args.kind] if args.kind else list(registry.KINDS)
    for kind in kinds:
        print(f"{kind}:")
        components = list(registry.registry(kind))
        if not components:
            print("  (none)")
        width = max((len(c.name) for c in components), default=0)
        for component in components:
            origin = component.provider
            if component.entry_point:
                origin += f" [{component.entry_point}]"
            summary = f"  {component.summary}" if component.summary else ""
            print(f"  {component.name:<{width}}  ({origin}){summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
