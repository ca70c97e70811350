"""Paper 000's driving simulator: a random road, a MuJoCo car, two synthetic drivers.

`road` builds and queries roads, `car` is the dm_control domain (MJCF, Physics, Task,
environment factory), `drivers` holds the synthetic Oliver and Stan, `perturb` disturbs demonstrations
(DART), `drive` runs and logs drives and adapts learned models, `render` draws the driver's view.
`_compiled` is `drive`'s loop in compiled code: the same drive, bitwise, about 20 times
faster than stepping the dm_control environment from Python, which stays the reference.
"""

import os

# These machines have no display: render offscreen unless the caller chose otherwise.
# dm_control reads this once, when first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from hmmskill.worlds.driving.car import (  # noqa: E402
    CarPhysics,
    CarSpec,
    DrivingTask,
    TaskSpec,
    make_environment,
)
from hmmskill.worlds.driving.drivers import (  # noqa: E402
    Driver,
    DriverParams,
    driver_preset,
    make_driver,
)
from hmmskill.worlds.driving.drives import (  # noqa: E402
    DriveLog,
    ModelDriver,
    drive,
    jitter_previous_commands,
    model_features,
)
from hmmskill.worlds.driving.perturb import Perturbation, Perturber  # noqa: E402
from hmmskill.worlds.driving.render import render_driver_view  # noqa: E402
from hmmskill.worlds.driving.road import Road, RoadSpec  # noqa: E402

__all__ = [
    "CarPhysics", "CarSpec", "DriveLog", "Driver", "DriverParams", "DrivingTask",
    "ModelDriver", "Perturbation", "Perturber", "Road", "RoadSpec", "TaskSpec", "drive", "driver_preset",
    "jitter_previous_commands",
    "make_driver", "make_environment", "model_features", "render_driver_view",
]
