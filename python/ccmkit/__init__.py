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

# ---- argument types: pybind11's "incompatible function arguments" names no argument ----------------
# The compiled functions convert arrays, systems and metrics themselves (TypeError naming the
# argument); for the plain float / int / bool / str parameters pybind11 only prints the whole
# signature. These wrappers re-raise that TypeError naming the first argument whose type does not
# fit (from the signature pybind11 puts on the first docstring line), or re-raise it unchanged.

import functools as _functools
import numbers as _numbers
import re as _re

_PLAIN_TYPES = {"float": _numbers.Real, "int": _numbers.Integral, "bool": (bool,), "str": (str,)}


def _signature(doc):
    """[(name, type)] from 'name(a: T, b: T = d) -> R' (None when not of that form)."""
    m = _re.match(r"^[\w.]*\((.*)\)\s*->", (doc or "").lstrip().split("\n", 1)[0])
    if not m:
        return None
    out, depth, cur = [], 0, ""
    for ch in m.group(1) + ",":
        if ch in "[(<{":
            depth += 1
        elif ch in "])>}":
            depth -= 1
        if ch == "," and depth == 0:
            if cur.strip() and cur.strip() != "*":
                name, _, rest = cur.strip().partition(":")
                out.append((name.strip(), rest.split("=")[0].strip()))
            cur = ""
        else:
            cur += ch
    return out


def _diagnose(where, doc, args, kwargs):
    params = _signature(doc)
    if params is None:
        return None
    bound = dict(zip([n for n, _ in params], args))  # args include self for methods
    bound.update(kwargs)
    for name, typ in params:
        if name not in bound or typ not in _PLAIN_TYPES:
            continue
        v = bound[name]
        if typ == "bool":
            ok = isinstance(v, bool) or type(v).__name__ == "bool_"
        else:
            ok = isinstance(v, _PLAIN_TYPES[typ]) and not (typ != "bool" and isinstance(v, bool) and typ == "str")
        if not ok:
            arg = where.rsplit(".", 1)[-1] if name == "arg0" else name
            head = where.rsplit(".", 1)[0] if name == "arg0" else where
            return f"{head}: {arg} must be {typ}, got {type(v).__name__}"
    rest = [(n, typ) for n, typ in params if n != "self"]
    if len(rest) == 1 and rest[0][0] in bound:  # a setter or a one-argument function: that argument
        n, typ = rest[0]
        arg = where.rsplit(".", 1)[-1] if n == "arg0" else n
        head = where.rsplit(".", 1)[0] if n == "arg0" else where
        friendly = "an array of floats" if typ.startswith("numpy.ndarray") else typ
        v = bound[n]
        if typ in _PLAIN_TYPES and isinstance(v, _PLAIN_TYPES[typ]):
            return f"{head}: {arg} = {v!r} is out of range (for example a negative seed or a count beyond 2^31)"
        return f"{head}: {arg} must be {friendly}, got {type(v).__name__}"
    return None


class _Default:
    """A default value pybind11 prints but Python cannot rebuild (e.g. a settings object)."""

    def __init__(self, text):
        self.text = text

    def __repr__(self):
        return self.text


def _inspect_signature(doc):
    """An inspect.Signature from pybind11's signature line (pybind11 functions have none)."""
    import ast
    import inspect
    m = _re.match(r"^[\w.]*\((.*)\)\s*->\s*(.*)$", (doc or "").lstrip().split("\n", 1)[0])
    if not m:
        return None
    params, kind, depth, cur = [], inspect.Parameter.POSITIONAL_OR_KEYWORD, 0, ""
    for ch in m.group(1) + ",":
        if ch in "[(<{":
            depth += 1
        elif ch in "])>}":
            depth -= 1
        if ch == "," and depth == 0:
            item = cur.strip()
            cur = ""
            if not item:
                continue
            if item == "*":
                kind = inspect.Parameter.KEYWORD_ONLY
                continue
            head, eq, default = item.partition(" = ")
            name, _, annotation = head.partition(":")
            value = inspect.Parameter.empty
            if eq:
                try:
                    value = ast.literal_eval(default.strip())
                except (ValueError, SyntaxError):
                    value = _Default(default.strip())
            params.append(inspect.Parameter(name.strip(), kind, default=value, annotation=annotation.strip() or
                                            inspect.Parameter.empty))
        else:
            cur += ch
    try:
        return inspect.Signature(params, return_annotation=m.group(2).strip())
    except ValueError:
        return None


def _named_type_errors(fn, where):
    params = _signature(fn.__doc__) or []
    names = [n for n, _ in params]
    # pybind11's bool conversion takes None for False: refuse it (a None is never meant as False).
    bools = [(i, n) for i, (n, typ) in enumerate(params) if typ == "bool"]

    @_functools.wraps(fn)
    def wrapper(*args, **kwargs):
        for i, n in bools:
            if (i < len(args) and args[i] is None) or (n in kwargs and kwargs[n] is None):
                arg = where.rsplit(".", 1)[-1] if n == "arg0" else n
                head = where.rsplit(".", 1)[0] if n == "arg0" else where
                raise TypeError(f"{head}: {arg} must be bool, got NoneType")
        try:
            return fn(*args, **kwargs)
        except TypeError as e:
            if "incompatible function arguments" not in str(e) and "incompatible constructor arguments" not in str(e):
                raise
            msg = _diagnose(where, fn.__doc__, args, kwargs)
            if msg is None:
                raise
            raise TypeError(msg) from None
    signature = _inspect_signature(fn.__doc__)
    if signature is not None:
        wrapper.__signature__ = signature  # inspect.signature / help() show the parameters
    return wrapper


def _wrap_module_and_classes():
    g = globals()
    for name, obj in list(vars(_ccmkit).items()):
        if name.startswith("_"):
            continue
        if callable(obj) and not isinstance(obj, type) and type(obj).__name__ == "builtin_function_or_method":
            g[name] = _named_type_errors(obj, name)
        elif isinstance(obj, type):
            for attr, member in list(vars(obj).items()):
                if attr.startswith("__") and attr != "__init__":
                    continue
                if isinstance(member, property):
                    if member.fset is not None and type(member.fset).__name__ in ("builtin_function_or_method",
                                                                                   "instancemethod"):
                        setattr(obj, attr, property(member.fget, _named_type_errors(member.fset, f"{name}.{attr}"),
                                                    member.fdel, member.__doc__))
                    continue
                fn = getattr(obj, attr)
                if type(fn).__name__ in ("builtin_function_or_method", "instancemethod"):
                    setattr(obj, attr, _named_type_errors(fn, f"{name}.{attr}" if attr != "__init__" else name))


_wrap_module_and_classes()

_SETTINGS_CLASSES = (ControllerSettings, SynthesisSettings, CertifySettings, IlqgSettings)
for _cls in _SETTINGS_CLASSES:
    _install_settings_protocol(_cls)
del _cls, _old, _new

__all__ = [n for n in dir() if not n.startswith("_")] + ["__version__"]
