"""Installed package versions for the benchmarks' headers (reporting only)."""

from __future__ import annotations


def package_version(name: str) -> str:
    """The installed version of distribution ``name``, or ``"not installed"``."""
    try:
        from importlib.metadata import version
        return version(name)
    except Exception:  # noqa: BLE001 - reporting only
        return "not installed"
