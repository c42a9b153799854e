"""The errors that are the input's, which the command line reports in a line (exit status 2), and the
machine's (exit status 1)."""
from catenary_sim.analysis import AnalysisError
from catenary_sim.config import ConfigError
from catenary_sim.formfinding import FormFindingError
from catenary_sim.modal import ModalError
from catenary_sim.bag_writer import RecordingError, RepairError
from catenary_sim.runner import LockstepStalled
from catenary_sim.simulation import RunError
from catenary_sim.statics import StaticsError
from catenary_sim.steppers import StepError
from catenary_sim.sweep import SweepError

USER_ERRORS = (ConfigError, FormFindingError, RunError, StepError, LockstepStalled, AnalysisError, RepairError,
               ModalError, StaticsError, FileExistsError, TimeoutError, SweepError)
MACHINE_ERRORS = (RecordingError,)
"""The machine's faults (a full disk): reported in a line too, with exit status 1, since nothing in the input
was wrong and the same command may succeed where there is room."""
MACHINE_EXIT = 1
