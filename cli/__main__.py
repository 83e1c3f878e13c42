"""``python -m cli``: the same as the ``baxter-lfd`` console script."""

from .entry import main

main()
