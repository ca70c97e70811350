"""SM^2 teleoperated ORU-exchange world and operator model (paper 001).

arm: MJCF, Physics, Task and environment factory; ik: resolved-rate IK with a
null-space posture term; operator: the stochastic teleoperator; record: the 100
recorded operations and their replay; closed_loop: the operator run through a
corrector (hmmskill.correction) and what came of it; _compiled: the control steps
between two samples in compiled code (bitwise env.step's; ``engine="dm_control"`` on
record, replay and closed_loop keeps env.step, the reference).
"""

from hmmskill.worlds.sm2.arm import (BODY_NAMES, GRASP_HEIGHT, OruExchange, Physics, WorldParams,
                                     make_environment, scene_geometry)
from hmmskill.worlds.sm2.ik import IKParams
from hmmskill.worlds.sm2.operator import PHASES, QUALITIES, Operator, OperatorParams
from hmmskill.worlds.sm2.record import (Operation, record_operation, record_operations,
                                        replay_operation)

__all__ = [
    "BODY_NAMES", "GRASP_HEIGHT", "IKParams", "Operation", "Operator", "OperatorParams",
    "OruExchange", "PHASES", "Physics", "QUALITIES", "WorldParams", "make_environment",
    "record_operation", "record_operations", "replay_operation", "scene_geometry",
]
