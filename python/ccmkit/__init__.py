"""ccmkit: control contraction metrics, iLQG and Robust MPPI from Python.

The C++ core (ccmkit::runtime, ccmkit::offline) does the work; arrays are numpy float64.
Errors from C++ arrive as ValueError (bad arguments, invalid metric files) or RuntimeError with
the C++ message. See the README section "Python" for a tour.
"""
from ._ccmkit import *  # noqa: F401,F403
from ._ccmkit import (CcmFeedback, CertifySettings, ControllerSettings, IlqgSettings, Metric, SynthesisSettings,
                      System, UserSystem, load_metric, make_controller, synthesize, systems)

__all__ = [n for n in dir() if not n.startswith("_")]


def system_names():
    """Names of the built-in systems."""
    return [s.name for s in systems()]
