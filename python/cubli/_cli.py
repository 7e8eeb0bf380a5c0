"""The ``cubli`` command that ``pip install`` puts on the PATH: the binary's command line, run
by the extension in this process (the same code as ``cargo install``'s binary)."""

import sys

from . import _cubli


def main() -> None:
    sys.stdout.flush()
    sys.exit(_cubli.main(["cubli", *sys.argv[1:]]))
