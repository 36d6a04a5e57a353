"""The API as documented: docstrings on every public name, the .pyi stubs match the module,
__version__, settings objects (keywords, repr, copy, pickle), one name per concept (issue 34)."""
import ast
import copy
import inspect
import pathlib
import pickle
import re

import numpy as np
import pytest

import ccmkit
from ccmkit import _ccmkit

STUBS = pathlib.Path(ccmkit.__file__).with_name("_ccmkit.pyi")


def public_members():
    """(qualified name, object) of every public function, class, method and property of _ccmkit."""
    out = []
    for name, obj in vars(_ccmkit).items():
        if name.startswith("_"):
            continue
        if inspect.isclass(obj):
            out.append((name, obj))
            for attr, member in vars(obj).items():
                if attr.startswith("_") and attr != "__init__":
                    continue
                if attr == "__init__" and not callable(member):
                    continue
                out.append((f"{name}.{attr}", member))
        elif callable(obj):
            out.append((name, obj))
    return out


def test_every_public_name_has_a_docstring():
    missing = [n for n, o in public_members() if not (getattr(o, "__doc__", None) or "").strip()
               or (isinstance(o, property) and not (o.__doc__ or "").strip())]
    assert missing == []


def test_help_shows_units():
    text = ccmkit.ControllerSettings.dt.__doc__ + ccmkit.Metric.contraction_rate.__doc__
    assert "[s]" in text and "[1/s]" in text


def test_inspect_signature_works():
    sig = inspect.signature(ccmkit.make_controller)
    assert list(sig.parameters)[:3] == ["algorithm", "backend", "system"]
    assert sig.parameters["backend"].default == "cpu"
    assert list(inspect.signature(ccmkit.Metric.verify).parameters) == ["self", "system", "points", "threads"]
    assert inspect.signature(ccmkit.load_metric).parameters["trust"].kind == inspect.Parameter.KEYWORD_ONLY


def test_version():
    assert re.fullmatch(r"\d+\.\d+\.\d+", ccmkit.__version__)


# ---- stubs --------------------------------------------------------------------------------------

def stub_tree():
    return ast.parse(STUBS.read_text())


def stub_names():
    """{'name': [parameter names]} for functions, {'Class.attr': [...] or None} for members."""
    out = {}
    for node in stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = [a.arg for a in node.args.args + node.args.kwonlyargs]
        elif isinstance(node, ast.ClassDef):
            out[node.name] = None
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    out[f"{node.name}.{item.name}"] = [a.arg for a in item.args.args + item.args.kwonlyargs][1:]
                elif isinstance(item, ast.AnnAssign):
                    out[f"{node.name}.{item.target.id}"] = None
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = None
    return out


def pybind_parameters(obj):
    """Parameter names from pybind11's signature line 'name(a: T, b: T = d) -> R' (first overload)."""
    doc = (obj.__doc__ or "").strip().splitlines()[0]
    m = re.match(r"^[\w.]+\((.*)\) ->", doc)
    assert m, doc
    params = [p.split(":")[0].strip() for p in re.split(r",\s*(?![^\[]*\])", m.group(1)) if p.strip()]
    return [p for p in params if p not in ("self", "*")]


def test_stubs_cover_the_module_and_match_parameter_names():
    stubs = stub_names()
    module = {n: o for n, o in public_members()}
    for name in ["max_threads", "geodesic_state_dimensions", "ccm_capacities", "gpu_ccm_capacity", "__version__"]:
        assert name in stubs
    missing = sorted(n for n in module if n not in stubs and not n.endswith(".__init__") and "." in n
                     and not n.split(".")[1].startswith("_"))
    missing += sorted(n for n in module if "." not in n and n not in stubs)
    assert missing == [], "in the module, not in _ccmkit.pyi"
    def exists(n):
        head, _, tail = n.partition(".")
        return hasattr(_ccmkit, head) and (not tail or hasattr(getattr(_ccmkit, head), tail))
    extra = sorted(n for n in stubs if not exists(n))
    assert extra == [], "in _ccmkit.pyi, not in the module"
    for name, params in stubs.items():
        obj = module.get(name)
        if params is None or obj is None or isinstance(obj, property) or inspect.isclass(obj):
            continue
        if name.endswith(".__init__") and getattr(obj, "__module__", "") == "ccmkit":
            continue  # the settings' keyword constructor
        assert pybind_parameters(obj) == params, name


def test_stubs_are_valid_python_and_importable_names():
    compile(STUBS.read_text(), str(STUBS), "exec")
    compile(STUBS.with_name("__init__.pyi").read_text(), "__init__.pyi", "exec")


# ---- settings objects ---------------------------------------------------------------------------

SETTINGS = [ccmkit.ControllerSettings, ccmkit.SynthesisSettings, ccmkit.CertifySettings, ccmkit.IlqgSettings]


@pytest.mark.parametrize("cls", SETTINGS)
def test_settings_keywords_repr_copy_pickle(cls):
    default = cls()
    assert repr(default).startswith(cls.__name__ + "(")
    field = {"ControllerSettings": ("horizon", 17), "SynthesisSettings": ("degree", 3),
             "CertifySettings": ("grid_budget", 123), "IlqgSettings": ("max_iterations", 7)}[cls.__name__]
    s = cls(**{field[0]: field[1]})
    assert getattr(s, field[0]) == field[1] and s != default
    assert f"{field[0]}={field[1]}" in repr(s)
    for other in (copy.copy(s), copy.deepcopy(s), pickle.loads(pickle.dumps(s))):
        assert type(other) is cls and other == s and other is not s
    with pytest.raises(TypeError, match="unknown setting 'no_such_field'"):
        cls(no_such_field=1)


def test_nested_and_array_settings_survive_pickle():
    s = ccmkit.SynthesisSettings(region_lower=np.array([-1.0, -2.0]), region_upper=np.array([1.0, 2.0]))
    s.certify.threads = 3
    t = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(t.region_lower, [-1.0, -2.0])
    assert t.certify.threads == 3
    c = ccmkit.ControllerSettings(sigma=np.diag([1.0, 2.0]), seed=2**63)
    d = copy.deepcopy(c)
    np.testing.assert_array_equal(d.sigma, np.diag([1.0, 2.0]))
    assert d.seed == 2**63


# ---- names --------------------------------------------------------------------------------------

def test_one_name_per_concept_with_deprecated_aliases(manchester_metric):
    s = ccmkit.ControllerSettings(temperature=2.5)
    with pytest.deprecated_call():
        assert s.lambda_ == 2.5
    with pytest.deprecated_call():
        s.lambda_ = 0.5
    assert s.temperature == 0.5
    with pytest.deprecated_call():
        assert manchester_metric.lambda_ == manchester_metric.contraction_rate
    t = ccmkit.SynthesisSettings()
    with pytest.deprecated_call():
        t.lambda_ = 0.7
    assert t.contraction_rate == 0.7
    with pytest.deprecated_call():
        fb = ccmkit.CcmFeedback("manchester3", manchester_metric, lambda_=0.3)
    assert fb.contraction_rate == 0.3
    assert "temperature" in ccmkit.ControllerSettings.temperature.__doc__
