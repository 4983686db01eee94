"""axisid: system identification and axis dynamics of a dental-implant robot's wrist.

Bindings of the C++ libraries libaxis and libident (pybind11): logs, model files, simulation
with every integrator, fitting, validation, and the wrist (kinematics, tolerance maps,
workspace, calibration, closed loop). Units: those of the log for the axis signals and
parameters; seconds; radians and millimetres for the wrist. Guide: docs/python.md.
"""
from ._axisid import *  # noqa: F401,F403
from ._axisid import __version__, InputError, NumericalError, PlotError  # noqa: F401

from . import _axisid as _ext

# The classes report the package as their module (axisid.InputError, not axisid._axisid...).
for _name in dir(_ext):
    _obj = getattr(_ext, _name)
    if isinstance(_obj, type) and getattr(_obj, "__module__", "") == _ext.__name__:
        _obj.__module__ = __name__
del _name, _obj, _ext
