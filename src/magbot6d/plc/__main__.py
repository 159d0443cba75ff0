"""``python -m magbot6d.plc [--check] [PLC_DIR]``: write (or check) the TwinCAT files generated from ``plc/*.st``."""

from __future__ import annotations

import argparse
import sys

from magbot6d.plc import plc_dir
from magbot6d.plc.sources import GENERATED_DIR, stale, write


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m magbot6d.plc", description=__doc__)
    parser.add_argument("plc", nargs="?", default=None, help="the folder with the .st sources (default: plc/)")
    parser.add_argument("--check", action="store_true", help="only say whether the generated files are up to date")
    args = parser.parse_args(argv)
    root = plc_dir(args.plc)
    if args.check:
        problems = stale(root)
        for problem in problems:
            print(problem)
        if problems:
            print(f"run: python -m magbot6d.plc  (regenerates {root / GENERATED_DIR})")
            return 1
        print(f"{root / GENERATED_DIR} is up to date")
        return 0
    written = write(root)
    for path in written:
        print(f"wrote {path}")
    if not written:
        print(f"{root / GENERATED_DIR} was up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
