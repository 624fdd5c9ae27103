"""The four-mass equations of Liu & Nigg (2000), section 2: kept under their old names; they live in
``wobblejax.models.liu_nigg_2000``."""

from .models.liu_nigg_2000 import STATE_NAMES as STATE_NAMES
from .models.liu_nigg_2000 import ground_force as ground_force
from .models.liu_nigg_2000 import total_energy as total_energy
from .models.liu_nigg_2000 import touchdown_state as touchdown_state
from .models.liu_nigg_2000 import vector_field as vector_field
