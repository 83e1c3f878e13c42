"""The bundled scenarios: one TOML file per experiment of the paper.

A package only so that the ``.toml`` files ship in the wheel as package data;
``cli.scenario.scenario_dir`` finds them with ``importlib.resources``, and
``baxter-lfd run <name>`` runs them by name from any directory.
"""
