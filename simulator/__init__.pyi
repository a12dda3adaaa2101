"""The public face of :mod:`simulator` (type stub): each public name and the module that defines it.

The package loads these names on first use from this list (``lazy_loader.attach_stub``);
type checkers read it as the package's interface. A name added here is public.
"""

from .assembly import NODE_NAMES as NODE_NAMES
from .assembly import DrivetrainModel as DrivetrainModel
from .crack import CrackStiffness as CrackStiffness
from .crack import crack_stiffness as crack_stiffness
from .cylinder import CylinderKinematics as CylinderKinematics
from .encoder import ENCODER_PRESETS as ENCODER_PRESETS
from .encoder import SENSOR_NODE as SENSOR_NODE
from .encoder import EncoderSpec as EncoderSpec
from .encoder import encoder_spec as encoder_spec
from .encoder import synthesize_trace as synthesize_trace
from .encoder import write_trace as write_trace
from .errors import BeyondModelledRangeWarning as BeyondModelledRangeWarning
from .errors import ConditionError as ConditionError
from .errors import ParameterError as ParameterError
from .errors import SimulatorError as SimulatorError
from .errors import SimulatorWarning as SimulatorWarning
from .errors import UnsteadyResponseWarning as UnsteadyResponseWarning
from .identify import PAPER_TABLE5 as PAPER_TABLE5
from .identify import identify as identify
from .imperfections import MODELLED_RANGES as MODELLED_RANGES
from .imperfections import Imperfections as Imperfections
from .imperfections import encoder_geometric_errors as encoder_geometric_errors
from .load import load_torque as load_torque
from .machine import rated_torque_nm as rated_torque_nm
from .mesh import MeshStiffness as MeshStiffness
from .mesh import mesh_stiffness as mesh_stiffness
from .modal import ModalResult as ModalResult
from .modal import modal_analysis as modal_analysis
from .modal import natural_frequencies as natural_frequencies
from .operating_point import MEAN_LOADS as MEAN_LOADS
from .operating_point import SPEED_RANGE_HZ as SPEED_RANGE_HZ
from .operating_point import MeanLoad as MeanLoad
from .operating_point import OperatingPoint as OperatingPoint
from .operating_point import check_mean_load as check_mean_load
from .order_response import OrderExcitation as OrderExcitation
from .order_response import order_excitation as order_excitation
from .order_response import order_phasors as order_phasors
from .parameters import CrankshaftParameters as CrankshaftParameters
from .parameters import CylinderParameters as CylinderParameters
from .parameters import DampingParameters as DampingParameters
from .parameters import DrivenShaftParameters as DrivenShaftParameters
from .parameters import DrivetrainParameters as DrivetrainParameters
from .parameters import GasPressureParameters as GasPressureParameters
from .parameters import GearboxParameters as GearboxParameters
from .parameters import LoadParameters as LoadParameters
from .presets import DEFAULT_SET as DEFAULT_SET
from .presets import PARAMETER_SETS as PARAMETER_SETS
from .presets import load_parameter_set as load_parameter_set
from .pressure import PressureCurve as PressureCurve
from .pressure import pressure_curve as pressure_curve
from .response import Condition as Condition
from .response import Response as Response
from .response import mean_matrices as mean_matrices
from .response import simulate as simulate
from .response import simulate_many as simulate_many
