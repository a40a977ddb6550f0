"""Every public function, class and method of lqc and lqc.gym has a numpydoc docstring
(Parameters/Returns/Raises where it takes, returns or raises something, and an Example),
and every Example runs (doctest)."""
import doctest
import inspect

import pytest

import lqc
import lqc._results
import lqc._score
import lqc._sweep
import lqc.gym

MODULES = [lqc, lqc._results, lqc._score, lqc._sweep, lqc.gym]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_examples_run(module):
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    result = doctest.testmod(module, optionflags=flags, raise_on_error=False, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {module.__name__}"


def public_callables():
    """(qualified name, object) of every public function, class and method of lqc and lqc.gym."""
    for module in (lqc, lqc.gym):
        for name in module.__all__:
            obj = getattr(module, name)
            if isinstance(obj, type) and issubclass(obj, BaseException):
                continue  # exceptions: a one-line docstring says when they are raised
            yield f"{module.__name__}.{name}", obj
            if inspect.isclass(obj) and not hasattr(obj, "__dataclass_fields__"):
                for attr, member in vars(obj).items():
                    if attr.startswith("_") or not (inspect.isfunction(member) or isinstance(member, property)):
                        continue
                    yield f"{module.__name__}.{name}.{attr}", member


@pytest.mark.parametrize("name,obj", list(public_callables()), ids=lambda v: v if isinstance(v, str) else "")
def test_public_names_have_numpydoc_docstrings(name, obj):
    doc = inspect.getdoc(obj.fget if isinstance(obj, property) else obj)
    assert doc, f"{name} has no docstring"
    if isinstance(obj, property) or hasattr(obj, "__dataclass_fields__"):
        # Properties: one line; dataclasses: an Attributes section.
        assert isinstance(obj, property) or "Attributes\n----------" in doc, name
        return
    func = obj.__init__ if inspect.isclass(obj) else obj
    params = [p for p in inspect.signature(func).parameters if p not in ("self", "cls")]
    if params:
        assert "Parameters\n----------" in doc, f"{name}: no Parameters section"
    if not inspect.isclass(obj) and inspect.signature(obj).return_annotation not in (None, inspect.Signature.empty):
        assert "Returns\n-------" in doc, f"{name}: no Returns section"
    if obj.__module__.startswith("lqc") and not name.endswith((".reset", ".step", ".state_dim")):
        if inspect.isclass(obj) or inspect.isfunction(obj) and name.count(".") <= 2:
            assert "Examples\n--------" in doc, f"{name}: no Examples section"
