"""``python -m cli``: the same as the ``baxter-lfd`` console script."""

from .main import main

main()
