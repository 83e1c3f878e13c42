"""The ``baxter-lfd`` command line and its building blocks.

* :mod:`cli.main`: the click commands (``envs``, ``capture``, ``fit``, ``retarget``,
  ``track``, ``run``, ``report``);
* :mod:`cli.stages`: the pipeline's stages as functions;
* :mod:`cli.scenario`: scenario files (schema, validation, overrides);
* :mod:`cli.run`: a scenario end to end into a run directory;
* :mod:`cli.artifacts`: file names, formats and atomic writers;
* :mod:`cli.recording`: rerun logging of the stages, with :mod:`cli.rerun_geometry` (MuJoCo
  geoms as rerun shapes) and :mod:`cli.rerun_viewer` (the viewer process);
* :mod:`cli.report`: figures; :mod:`cli.progress`: stage lines and progress bars.
"""
