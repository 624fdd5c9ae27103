"""wobblejax: a differentiable JAX simulator of the Liu & Nigg (2000) running-impact model."""

import jax

jax.config.update("jax_enable_x64", True)

from ._c3d import read_grf_c3d as read_grf_c3d  # noqa: E402
from ._contact import contact_force as contact_force  # noqa: E402
from ._fit import FitResult as FitResult  # noqa: E402
from ._fit import ShoeFit as ShoeFit  # noqa: E402
from ._fit import fit as fit  # noqa: E402
from ._fit import fit_shoe as fit_shoe  # noqa: E402
from ._fit_stances import StanceFit as StanceFit  # noqa: E402
from ._fit_stances import fit_stances as fit_stances  # noqa: E402
from ._forceplate import ForcePlate as ForcePlate  # noqa: E402
from ._forceplate import example_trial as example_trial  # noqa: E402
from ._forceplate import read_force_plate as read_force_plate  # noqa: E402
from ._identify import BodyFit as BodyFit  # noqa: E402
from ._identify import Profile as Profile  # noqa: E402
from ._identify import fit_body as fit_body  # noqa: E402
from ._identify import profile_likelihood as profile_likelihood  # noqa: E402
from ._io import GrfCurve as GrfCurve  # noqa: E402
from ._io import PendulumCurve as PendulumCurve  # noqa: E402
from ._io import read_grf_csv as read_grf_csv  # noqa: E402
from ._io import read_pendulum_csv as read_pendulum_csv  # noqa: E402
from ._metrics import METRIC_KEYS as METRIC_KEYS  # noqa: E402
from ._metrics import Metrics as Metrics  # noqa: E402
from ._metrics import metrics as metrics  # noqa: E402
from ._model import STATE_NAMES as STATE_NAMES  # noqa: E402
from ._model import total_energy as total_energy  # noqa: E402
from ._model import touchdown_state as touchdown_state  # noqa: E402
from ._model import vector_field as vector_field  # noqa: E402
from ._params import GRAVITY as GRAVITY  # noqa: E402
from ._params import Body as Body  # noqa: E402
from ._params import Shoe as Shoe  # noqa: E402
from ._params import replace as replace  # noqa: E402
from ._pendulum import PendulumRun as PendulumRun  # noqa: E402
from ._pendulum import pendulum as pendulum  # noqa: E402
from ._sensitivity import SensitivityTable as SensitivityTable  # noqa: E402
from ._sensitivity import SobolResult as SobolResult  # noqa: E402
from ._sensitivity import gradient as gradient  # noqa: E402
from ._sensitivity import sensitivity as sensitivity  # noqa: E402
from ._sensitivity import sobol as sobol  # noqa: E402
from ._simulate import STATUS as STATUS  # noqa: E402
from ._simulate import Run as Run  # noqa: E402
from ._simulate import simulate as simulate  # noqa: E402
from ._stances import Stance as Stance  # noqa: E402
from ._stances import Stances as Stances  # noqa: E402
from ._stances import stances as stances  # noqa: E402
from ._sweep import BatchResult as BatchResult  # noqa: E402
from ._sweep import SweepResult as SweepResult  # noqa: E402
from ._sweep import simulate_batch as simulate_batch  # noqa: E402
from ._sweep import sweep as sweep  # noqa: E402

__version__ = "0.1.0"
