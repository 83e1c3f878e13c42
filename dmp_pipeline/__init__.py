"""baxter-lfd motion models: goal-filtered DMPs learned by GMM/GMR (paper sections II-III).

Public API::

    from dmp_pipeline import DemoSet, GMMDMP, LWRDMP, Trajectory

Modules: :mod:`~dmp_pipeline.demos` (DemoSet), :mod:`~dmp_pipeline.readers` (CSV and LASA
readers), :mod:`~dmp_pipeline.trajectory` (Trajectory; the DOF spaces ``"joint"``/``"task"``
and names that DemoSet, Trajectory and the models carry), :mod:`~dmp_pipeline.models`
(GMM-DMP, LWR-DMP), :mod:`~dmp_pipeline.dmp`, :mod:`~dmp_pipeline.gmm`, :mod:`~dmp_pipeline.gmr`
(the maths), :mod:`~dmp_pipeline.atomic` (atomic output files) and
:mod:`~dmp_pipeline.npz_format` (versioned ``.npz`` files).
"""

from .demos import DemoSet
from .dmp import DMPParameters
from .errors import InvalidInputError, NotFittedError
from .models import GMMDMP, LWRDMP, DMPModel
from .trajectory import Trajectory

__all__ = ["DemoSet", "DMPModel", "DMPParameters", "GMMDMP", "InvalidInputError", "LWRDMP",
           "NotFittedError", "Trajectory"]
__version__ = "0.1.0"
