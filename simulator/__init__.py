"""Simulator: the 8-DOF torsional model of the engine-gearbox drivetrain and its sensor signals.

Parameters (SI, each value with its provenance)
    :class:`DrivetrainParameters` and its groups, :func:`load_parameter_set`,
    :data:`PARAMETER_SETS`, :data:`DEFAULT_SET`
Elements
    :class:`CylinderKinematics`, :class:`PressureCurve`, :func:`pressure_curve`,
    :class:`MeshStiffness`, :func:`mesh_stiffness`, :class:`CrackStiffness`,
    :func:`crack_stiffness`, :func:`load_torque`
Assembly and modal analysis
    :class:`DrivetrainModel`, :data:`NODE_NAMES`, :func:`modal_analysis`,
    :func:`natural_frequencies`, :class:`ModalResult`
Time response
    :class:`Condition`, :class:`Response`, :func:`simulate`, :func:`simulate_many`,
    :data:`SPEED_RANGE_HZ` (the crank speeds the model is meant for),
    :class:`OperatingPoint` (mean load and backlash of many runs; :data:`MeanLoad`, :data:`MEAN_LOADS`)
    (Newmark kernel in :mod:`simulator.newmark`)
Steady order response (harmonic balance, for fitting a machine)
    :func:`mean_matrices`, :class:`OrderExcitation`, :func:`order_excitation`,
    :func:`order_phasors`
Load
    :func:`rated_torque_nm` (the propeller's torque at the rated point, T = c n²)
Sensor signals
    :class:`EncoderSpec`, :data:`ENCODER_PRESETS`, :data:`SENSOR_NODE`,
    :func:`encoder_spec`, :func:`synthesize_trace`, :func:`write_trace`
Identification and calibration against the paper
    :func:`identify` with :data:`PAPER_TABLE5` (inertias and stiffnesses against
    Table 5) and :mod:`simulator.calibrate` (pressure and load against Table 7)
Imperfections of a real machine
    :class:`Imperfections`, :func:`encoder_geometric_errors`, :data:`MODELLED_RANGES`
Errors and warnings
    :class:`SimulatorError` (``code`` on every error), :class:`ParameterError`,
    :class:`ConditionError`, :class:`SimulatorWarning`,
    :class:`UnsteadyResponseWarning`, :class:`BeyondModelledRangeWarning` in :mod:`simulator.errors`

``import simulator`` is cheap: the names are loaded on first use (``lazy_loader``
from the stub ``__init__.pyi`` beside this file, which lists each public name
with its module once and is the type checkers' interface), so that numba (the
kernel) and scipy (quadrature, the pressure ODE, splines, least squares) are
imported only by the work that needs them. The function :func:`identify` stays
the package attribute after ``import simulator.identify``.
"""

import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)
