"""axisid: system identification and axis dynamics of a dental-implant robot's wrist.

Bindings of the C++ libraries libaxis and libident (pybind11): logs, model files, simulation
with every integrator, fitting, validation, and the wrist (kinematics, tolerance maps,
workspace, calibration, closed loop). Units: those of the log for the axis signals and
parameters; seconds; radians and millimetres for the wrist. Guide: docs/python.md.
"""
from ._axisid import *  # noqa: F401,F403
from ._axisid import __version__, InputError, NumericalError, PlotError  # noqa: F401
