"""``python -m flexbvp``: the same as the ``flexbvp`` command."""

import sys

try:
    from .cli import command
except KeyboardInterrupt:  # Ctrl-C before the command could start: nothing was done
    sys.exit(130)

command()
