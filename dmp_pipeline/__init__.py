"""baxter-lfd motion models: goal-filtered DMPs learned by GMM/GMR (paper sections II-III).

Public API::

    from dmp_pipeline import DemoSet, GMMDMP, LWRDMP, Trajectory
"""

from .demos import DemoSet
from .dmp import DMPParameters
from .errors import InvalidInputError, NotFittedError
from .models import GMMDMP, LWRDMP, DMPModel
from .trajectory import Trajectory

__all__ = ["DemoSet", "DMPModel", "DMPParameters", "GMMDMP", "InvalidInputError", "LWRDMP",
           "NotFittedError", "Trajectory"]
__version__ = "0.1.0"
