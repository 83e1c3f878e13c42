"""``python -m cli``: the same as the ``baxter-lfd`` console script."""

import sys

try:
    from .main import main
except KeyboardInterrupt:                   # Ctrl-C while the command starts
    sys.stderr.write("error: interrupted\n")
    sys.exit(130)

main()
