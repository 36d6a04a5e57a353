"""ccmkit: control contraction metrics, iLQG and Robust MPPI from Python.

The C++ core (ccmkit::runtime, ccmkit::offline) does the work; arrays are numpy float64, states in
the raw units of each system (ccmkit.systems() lists them with their boxes), time in seconds.

Errors: None or a wrong type for an argument raises TypeError naming the function and the argument;
a wrong size, a non-finite entry, an invalid value or an invalid metric file raises ValueError with
the C++ message; a failed resource (e.g. threads that cannot start) raises RuntimeError. Ctrl-C
during a long call (a controller step, Metric.verify, synthesize, load_metric's re-check) raises
KeyboardInterrupt within milliseconds (synthesis: at the next progress line or dense check).

Names: `temperature` is the MPPI temperature (ControllerSettings), `contraction_rate` the CCM
contraction rate lambda [1/s] (Metric, SynthesisSettings, SynthesisResult, CcmFeedback). The old
name `lambda_` still works for one release with a DeprecationWarning.

See the README section "Python" for a tour and what a UserSystem can and cannot do.
"""
import copy as _copy
import warnings as _warnings

from . import _ccmkit
from ._ccmkit import *  # noqa: F401,F403
from ._ccmkit import (CcmFeedback, CertifySettings, ControllerSettings, IlqgSettings, Metric, SynthesisResult,
                      SynthesisSettings, System, UserSystem, load_metric, make_controller, synthesize, systems)

__version__ = _ccmkit.__version__


def system_names():
    """Names of the built-in systems (list of str, registry order)."""
    return [s.name for s in systems()]


# ---- settings objects: keyword construction, repr, equality, copy and pickle -----------------------

def _fields(cls):
    """The read-write properties of a pybind11 settings class, in definition order."""
    return [n for n, v in vars(cls).items() if isinstance(v, property) and v.fset is not None and not n.startswith("_")
            and n not in getattr(cls, "_deprecated_aliases", {})]


def _value_repr(v):
    try:
        import numpy as np
        if isinstance(v, np.ndarray):
            return "array(" + np.array2string(v, separator=", ") + ")" if v.size else "array([])"
    except ImportError:  # pragma: no cover
        pass
    return repr(v)


def _state(obj):
    out = {}
    for n in type(obj)._settings_fields:
        v = getattr(obj, n)
        if type(v) in _SETTINGS_CLASSES:
            v = ("__settings__", type(v).__name__, _state(v))
        out[n] = v
    return out


def _rebuild(class_name, state):
    """Pickle's constructor of a settings object (module-level so that pickle finds it)."""
    cls = globals()[class_name]
    obj = cls()
    _apply(obj, state)
    return obj


def _apply(obj, state):
    for n, v in state.items():
        if isinstance(v, tuple) and len(v) == 3 and v[0] == "__settings__":
            v = _rebuild(v[1], v[2])
        setattr(obj, n, v)


def _install_settings_protocol(cls):
    fields = _fields(cls)
    cls._settings_fields = tuple(fields)
    original_init = cls.__init__

    def __init__(self, **kwargs):
        original_init(self)
        for k, v in kwargs.items():
            if k not in fields and k not in getattr(cls, "_deprecated_aliases", {}):
                raise TypeError(f"{cls.__name__}: unknown setting {k!r}; the settings are: {', '.join(fields)}")
            setattr(self, k, v)

    __init__.__doc__ = (f"{cls.__name__}(**settings): the defaults, then each keyword set as the attribute of that "
                        f"name (TypeError for an unknown name). Settings: {', '.join(fields)}.")

    def __repr__(self):
        return f"{cls.__name__}(" + ", ".join(f"{n}={_value_repr(getattr(self, n))}" for n in fields) + ")"

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        import numpy as np
        for n in fields:
            a, b = getattr(self, n), getattr(other, n)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b:
                return False
        return True

    def __copy__(self):
        return _rebuild(cls.__name__, _state(self))

    def __deepcopy__(self, memo):
        return _rebuild(cls.__name__, _copy.deepcopy(_state(self), memo))

    def __reduce__(self):
        return (_rebuild, (cls.__name__, _state(self)))

    cls.__init__ = __init__
    cls.__repr__ = __repr__
    cls.__eq__ = __eq__
    cls.__hash__ = None  # mutable
    cls.__copy__ = __copy__
    cls.__deepcopy__ = __deepcopy__
    cls.__reduce__ = __reduce__


def _deprecated_alias(cls, old, new):
    """`old` as a deprecated property forwarding to `new` (kept for one release)."""
    message = f"{cls.__name__}.{old} is deprecated; use {cls.__name__}.{new}"

    def fget(self):
        _warnings.warn(message, DeprecationWarning, stacklevel=2)
        return getattr(self, new)

    target = vars(cls)[new]
    fset = None
    if isinstance(target, property) and target.fset is not None:
        def fset(self, value):
            _warnings.warn(message, DeprecationWarning, stacklevel=2)
            setattr(self, new, value)

    setattr(cls, old, property(fget, fset, doc=f"Deprecated alias of {new}."))
    aliases = dict(getattr(cls, "_deprecated_aliases", {}))
    aliases[old] = new
    cls._deprecated_aliases = aliases


for _cls, _old, _new in [(ControllerSettings, "lambda_", "temperature"), (Metric, "lambda_", "contraction_rate"),
                         (SynthesisSettings, "lambda_", "contraction_rate"),
                         (SynthesisSettings, "lambda_min", "contraction_rate_min"),
                         (SynthesisSettings, "lambda_max", "contraction_rate_max"),
                         (SynthesisResult, "lambda_", "contraction_rate"), (CcmFeedback, "lambda_", "contraction_rate")]:
    _deprecated_alias(_cls, _old, _new)

_SETTINGS_CLASSES = (ControllerSettings, SynthesisSettings, CertifySettings, IlqgSettings)
for _cls in _SETTINGS_CLASSES:
    _install_settings_protocol(_cls)
del _cls, _old, _new

__all__ = [n for n in dir() if not n.startswith("_")] + ["__version__"]
