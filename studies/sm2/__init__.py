"""Paper 001, section 5: HMM skill models of the SM^2 ORU exchange, in one space per study.

`sm2_cartesian` (Z position), `sm2_joint` (seven joints, one codebook per joint, the
product emission) and `sm2_velocity` (Z velocity) share everything here and differ
only in their schema's SPACE and defaults. Each study:

1. simulates the operator's 100 operations once (cached, shared by the three studies);
2. encodes them (16-point Hamming windows every 8 points, 16 FFT amplitudes, LBG) and
   trains a 5-state Bakis HMM with Baum-Welch, scoring every operation after each
   iteration (Figure 7) and at the end (Figures 8-10, `scores.csv`);
3. measures what the paper could not: how well the score separates smooth operations
   from sluggish or mistaken ones (the simulated operator's quality labels, which
   training and encoding never see);
4. the paper's three uses of the model: online update (operations fed one by one to
   `partial_fit`, ranking compared with batch training), correction (a causal monitor
   on per-window forward-score increments, scored against the planted mistakes) and
   selection (the best operation replayed by the robot and recorded).

Modules: `schema` (settings), `data` (simulation, cached), `training` (encoding,
Baum-Welch, Figure 7), `ranking`, `online`, `detection` (the monitor), `replay`
(selection and the recording), `figures`, `study` (the three studies: their schemas,
the blueprint and the run).
"""

from .data import SIMULATION
from .figures import monitor_curve_plot
from .online import online_models
from .schema import Sm2Study

__all__ = ["SIMULATION", "Sm2Study", "monitor_curve_plot", "online_models"]
