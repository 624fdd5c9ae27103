"""wobblejax: a differentiable JAX simulator of the Liu & Nigg (2000) running-impact model."""

import jax

jax.config.update("jax_enable_x64", True)

from ._contact import contact_force as contact_force  # noqa: E402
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
from ._simulate import STATUS as STATUS  # noqa: E402
from ._simulate import Run as Run  # noqa: E402
from ._simulate import simulate as simulate  # noqa: E402

__version__ = "0.1.0"
