"""Every public name has a numpydoc docstring with a runnable Examples section.

The public names are those in ``sklearn_tpgmr.__all__`` and in the ``__all__`` of every public
submodule (found with :mod:`pkgutil`; a module with a path component starting with ``_`` is
private). Each object is checked once, however many modules export it. The rule:

Functions (parsed with :class:`numpydoc.docscrape.FunctionDoc`)
    - a summary line;
    - a ``Parameters`` section when the signature has parameters, listing every one of them
      (``*args`` / ``**kwargs`` included);
    - a ``Returns`` section when the function returns something: its body (not counting nested
      functions, lambdas and classes) has a ``return`` with a value other than ``None``. A
      generator needs ``Yields`` instead. A function that only returns ``None`` (one that
      writes files, say) needs neither;
    - an ``Examples`` section holding at least one doctest example, other than an import, that
      is not marked ``+SKIP``, so that ``pytest --doctest-modules`` runs something of it.

Classes (parsed with :class:`numpydoc.docscrape.ClassDoc`)
    - a summary line, an ``Examples`` section as for functions;
    - a ``Parameters`` section listing every parameter of ``__init__`` (besides ``self``), when
      it takes any;
    - a summary line for every public method and property the package defines on the class or
      its package base classes (methods inherited from scikit-learn are documented there).

Constants (anything else in an ``__all__`` except dunders and modules)
    - a ``#:`` documentation comment on the assignment that defines them (found by Sphinx's
      :class:`~sphinx.pycode.ModuleAnalyzer` in whichever package module defines them), which
      is what the API reference shows for them.
"""

import ast
import doctest
import importlib
import inspect
import pkgutil
import sys
import textwrap

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc, NumpyDocString
from sphinx.pycode import ModuleAnalyzer

import sklearn_tpgmr


def _public_modules():
    modules = [sklearn_tpgmr]
    for info in pkgutil.walk_packages(sklearn_tpgmr.__path__, "sklearn_tpgmr."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            modules.append(importlib.import_module(info.name))
    return modules


def _public_objects():
    """``{dotted name: object}``, each object once, under the shortest path exporting it."""
    found = {}
    for module in sorted(_public_modules(), key=lambda m: m.__name__.count(".")):
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if name.startswith("__") or inspect.ismodule(obj):
                continue
            found.setdefault(id(obj), (f"{module.__name__}.{name}", obj))
    return dict(sorted(found.values(), key=lambda item: item[0]))


PUBLIC = _public_objects()
# Classes and functions carry docstrings; anything else (dicts, strings, the scorer instances of
# model_selection) is a constant documented by a ``#:`` comment.
CALLABLES = {n: o for n, o in PUBLIC.items() if inspect.isclass(o) or inspect.isfunction(o)}
CONSTANTS = {n: o for n, o in PUBLIC.items() if n not in CALLABLES}


# -- the rule -------------------------------------------------------------------------------------
def _own_nodes(function_node):
    """The AST nodes of a function's body, leaving out nested scopes and what they hold."""
    scopes = ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda | ast.ClassDef
    stack = [node for node in function_node.body if not isinstance(node, scopes)]
    while stack:
        node = stack.pop()
        yield node
        stack += [child for child in ast.iter_child_nodes(node) if not isinstance(child, scopes)]


def _return_kind(func):
    """``"yields"``, ``"returns"`` (a value other than None) or ``None``, read from the source."""
    func = inspect.unwrap(func)
    tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    node = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef))
    nodes = list(_own_nodes(node))
    if any(isinstance(n, ast.Yield | ast.YieldFrom) for n in nodes):
        return "yields"
    for n in nodes:
        if isinstance(n, ast.Return) and n.value is not None:
            if not (isinstance(n.value, ast.Constant) and n.value.value is None):
                return "returns"
    return None


def _signature_parameters(func, *, skip_first=False):
    params = list(inspect.signature(func).parameters.values())
    if skip_first:
        params = params[1:]
    names = []
    for p in params:
        prefix = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        names.append(prefix + p.name)
    return names


def _documented_parameters(doc):
    names = set()
    for item in doc["Parameters"]:
        names.update(part.strip() for part in item.name.split(","))
    return names


def _example_gaps(doc):
    text = "\n".join(doc["Examples"])
    if not text.strip():
        return ["no Examples section"]
    examples = doctest.DocTestParser().get_examples(text)
    runs = [ex for ex in examples if not ex.options.get(doctest.SKIP, False)]
    if not any(not ex.source.lstrip().startswith(("import ", "from ")) for ex in runs):
        return ["the Examples section runs no doctest beyond imports (none, or all +SKIP)"]
    return []


def _parameter_gaps(doc, expected):
    if not expected:
        return []
    if not doc["Parameters"]:
        return [f"no Parameters section (takes {', '.join(expected)})"]
    documented = _documented_parameters(doc)
    # numpydoc lets ``*args`` be written with or without its stars.
    missing = [p for p in expected if p not in documented and p.lstrip("*") not in documented]
    return [f"Parameters does not list {', '.join(missing)}"] if missing else []


def function_gaps(func):
    """What the docstring of ``func`` lacks under the rule of this module (empty: nothing)."""
    if not inspect.getdoc(func):
        return ["no docstring"]
    doc = FunctionDoc(func)
    gaps = [] if doc["Summary"] else ["no summary"]
    gaps += _parameter_gaps(doc, _signature_parameters(func))
    kind = _return_kind(func)
    if kind == "returns" and not doc["Returns"]:
        gaps.append("returns a value but has no Returns section")
    if kind == "yields" and not doc["Yields"]:
        gaps.append("is a generator but has no Yields section")
    return gaps + _example_gaps(doc)


def _package_members(cls):
    """Public methods and properties of ``cls`` defined by its package (not by scikit-learn)."""
    package = cls.__module__.partition(".")[0]
    for name, member in inspect.getmembers(cls):
        if name.startswith("_"):
            continue
        defining = next(klass for klass in cls.__mro__ if name in vars(klass))
        if defining.__module__.partition(".")[0] != package:
            continue
        raw = vars(defining)[name]
        if isinstance(raw, property | staticmethod | classmethod) or inspect.isfunction(raw):
            yield name, member


def class_gaps(cls):
    """What the docstring of ``cls`` and its methods lack under the rule of this module."""
    if not inspect.getdoc(cls):
        return ["no docstring"]
    doc = ClassDoc(cls)
    gaps = [] if doc["Summary"] else ["no summary"]
    init_params = []
    if "__init__" in {k for klass in cls.__mro__[:-1] for k in vars(klass)}:
        init_params = _signature_parameters(cls.__init__, skip_first=True)
    gaps += _parameter_gaps(doc, init_params)
    gaps += _example_gaps(doc)
    for name, member in _package_members(cls):
        text = inspect.getdoc(member)
        if not text or not NumpyDocString(text)["Summary"]:
            gaps.append(f"method or property {name} has no summary")
    return gaps


def constant_gaps(obj):
    """``[]`` when a package module defines ``obj`` under a ``#:`` documentation comment."""
    for modname, module in sorted(sys.modules.items()):
        if module is None or not modname.startswith("sklearn_tpgmr"):
            continue
        for attr, value in vars(module).items():
            if value is obj and not attr.startswith("__"):
                comments = ModuleAnalyzer.for_module(modname).find_attr_docs()
                if "".join(comments.get(("", attr), [])).strip():
                    return []
    return ["no #: documentation comment on its assignment"]


# -- the tests -------------------------------------------------------------------------------------
def test_public_names_found():
    """The walk reaches the top level, the subpackages and their constants."""
    assert "sklearn_tpgmr.TPGMR" in CALLABLES
    assert "sklearn_tpgmr.adapters.read_recording" in CALLABLES
    assert "sklearn_tpgmr.plotting.plot_grid_maps" in CALLABLES
    assert "sklearn_tpgmr.experiments.SETTINGS" in CONSTANTS
    assert "sklearn_tpgmr.model_selection.neg_trajectory_rmse_scorer" in CONSTANTS
    assert len(CALLABLES) > 50


@pytest.mark.parametrize("name", list(CALLABLES))
def test_docstring(name):
    obj = CALLABLES[name]
    gaps = class_gaps(obj) if inspect.isclass(obj) else function_gaps(obj)
    assert not gaps, f"{name}: " + "; ".join(gaps)


@pytest.mark.parametrize("name", list(CONSTANTS))
def test_constant_documented(name):
    gaps = constant_gaps(CONSTANTS[name])
    assert not gaps, f"{name}: " + "; ".join(gaps)


# -- the rule catches what it should ------------------------------------------------------------
def test_rule_catches_gaps():
    """Each part of the rule fails on a docstring that breaks it, and passes otherwise.

    The samples are local, so that ``--doctest-modules`` does not collect their examples.
    """

    def _bare(x, y=1):
        return x + y

    def _described(x):
        """Add one.

        Parameters
        ----------
        x : float
            A number.

        Examples
        --------
        >>> _described(1.0)  # doctest: +SKIP
        2.0
        """
        return x + 1

    def _writer(path, *args, **kwargs):
        """Write nothing anywhere.

        Parameters
        ----------
        path : str
            Ignored.
        *args, **kwargs
            Ignored.

        Examples
        --------
        >>> _writer("x")
        """

        def key(item):  # a nested function's return is not the writer's
            return item

        if not path:
            return None

    def _generator(n):
        """Count up.

        Parameters
        ----------
        n : int
            How far.

        Returns
        -------
        int
            Wrong section: this is a generator.

        Examples
        --------
        >>> list(_generator(2))
        [0, 1]
        """

        def inner():
            return 1

        yield from range(n)

    class _Thing:
        """A thing.

        Parameters
        ----------
        a : int
            A.

        Examples
        --------
        >>> _Thing(1).a
        1
        """

        def __init__(self, a, b=2):
            self.a, self.b = a, b

        def method(self):
            return self.a

    assert function_gaps(_bare) == ["no docstring"]
    gaps = function_gaps(_described)
    assert "returns a value but has no Returns section" in gaps
    assert any("runs no doctest beyond imports" in gap for gap in gaps)
    assert function_gaps(_writer) == []
    assert function_gaps(_generator) == ["is a generator but has no Yields section"]
    assert class_gaps(_Thing) == [
        "Parameters does not list b",
        "method or property method has no summary",
    ]
    assert constant_gaps({"a fresh": "dict"}) == ["no #: documentation comment on its assignment"]
    assert constant_gaps(sklearn_tpgmr.adapters.recordings.PLAIN_COLUMNS) == []
