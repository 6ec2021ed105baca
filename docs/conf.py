"""Sphinx configuration of the sklearn_tpgmr documentation.

Build with ``sphinx-build -W -b html docs docs/_build/html`` (see ``contributing.rst``).

The API reference (``api.rst``) is written by this file at every build from what the package
exports: the names in ``sklearn_tpgmr.__all__`` and in the ``__all__`` of each public submodule.
A name added to the package appears without editing the docs; a planned one that does not exist
yet is simply absent.
"""

import importlib
import inspect
import os
import pkgutil
import re
import sys
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from sphinx.pycode import ModuleAnalyzer

import sklearn_tpgmr

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "sphinxext"))

# -- project -------------------------------------------------------------------------------------
project = "sklearn-tpgmr"
author = "sklearn_tpgmr developers"
copyright = "sklearn_tpgmr developers, BSD-3-Clause"
version = release = sklearn_tpgmr.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints"]
default_role = "literal"

# -- autodoc / autosummary / numpydoc -----------------------------------------------------------
autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": True}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

# Methods the estimators inherit from scikit-learn are documented there; of those, only the ones a
# user of these estimators calls are repeated here. The rest (metadata routing, set_output) refer
# to scikit-learn's own pages and labels.
_SKLEARN_METHODS_SHOWN = {"get_params", "set_params", "fit_transform", "fit_predict"}


def _skip_sklearn_member(app, what, name, obj, skip, options):
    module = getattr(obj, "__module__", None) or ""
    if what == "class" and module.startswith("sklearn.") and name not in _SKLEARN_METHODS_SHOWN:
        return True
    return None


def _lookup(dotted):
    """The object a dotted path names, importing its module part; None if there is none."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _documented_name(target, module):
    """The documented name of what ``target`` (absolute, or relative to ``module``) refers to.

    Docstrings name objects by any public path (``sklearn_tpgmr.adapters.SawyerTrajectoryAdapter``,
    or ``task_parameter_vector`` inside ``sklearn_tpgmr.pgmm``); the API reference documents each
    once. Methods and attributes resolve through their class; a bare name resolves when exactly
    one documented object has it.
    """
    candidates = [f"{module}.{target}", target] if module else [target]
    for dotted in candidates:
        if not dotted.startswith("sklearn_tpgmr."):
            continue
        head, _, tail = dotted.rpartition(".")
        obj = _lookup(dotted)
        if obj is not None and id(obj) in DOCUMENTED:
            return DOCUMENTED[id(obj)]
        owner = _lookup(head)
        if inspect.isclass(owner) and id(owner) in DOCUMENTED and hasattr(owner, tail):
            return f"{DOCUMENTED[id(owner)]}.{tail}"
    # A bare name used in the docstring of a re-exported object: unique among documented names.
    matches = [full for full in DOCUMENTED.values() if full.rpartition(".")[2] == target]
    return matches[0] if len(matches) == 1 else None


def _resolve_alias(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    name = _documented_name(node["reftarget"], node.get("py:module"))
    if name is None or name == node["reftarget"]:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(
        env, node["refdoc"], app.builder, node["reftype"], name, node, contnode
    )


_BACKLINK = re.compile(r'href="([^"#]*gen_modules/([\w.]+)\.html)#([\w.]+)"')


def _fix_viewcode_backlinks(app, exception):
    """Point the "[docs]" links of the source pages at the anchors the API pages really have.

    viewcode keeps one module name per source file for those links: the first one it met, e.g.
    ``sklearn_tpgmr`` for ``mixture.py`` (``sklearn_tpgmr.TPGMM``), which is wrong for a name
    documented under its own module (``sklearn_tpgmr.mixture.local_data``). Each link's target
    page is named after the documented object, so its anchor is rebuilt from it.
    """
    if exception is not None or app.builder.format != "html":
        return

    def fix(match):
        href, page, anchor = match.groups()
        name, parts = page.rpartition(".")[2], anchor.split(".")
        if anchor.startswith(page) or name not in parts:
            return match.group(0)
        return f'href="{href}#{".".join([page, *parts[parts.index(name) + 1 :]])}"'

    for source in (Path(app.outdir) / "_modules").rglob("*.html"):
        text = source.read_text(encoding="utf-8")
        fixed = _BACKLINK.sub(fix, text)
        if fixed != text:
            source.write_text(fixed, encoding="utf-8")


def setup(app):
    app.connect("autodoc-skip-member", _skip_sklearn_member)
    app.connect("missing-reference", _resolve_alias)
    app.connect("build-finished", _fix_viewcode_backlinks)


# -- HTML ---------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"sklearn-tpgmr {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc", "sourcelink"],
}
html_sidebars = {"**": ["sidebar-nav-bs"]}
html_static_path = ["_static"]
html_css_files = ["custom.css"]  # wrap long names in the "On this page" sidebar

# -- intersphinx --------------------------------------------------------------------------------
# Inventories are fetched at build time. On a machine without network access every fetch would
# end in a warning (fatal under -W), so each site is probed first and only the reachable ones are
# used; set SKLEARN_TPGMR_DOCS_OFFLINE=1 to skip the probe. Offline, links to these projects are
# rendered as plain code.
_INTERSPHINX = {
    "python": "https://docs.python.org/3/",
    "numpy": "https://numpy.org/doc/stable/",
    "scipy": "https://docs.scipy.org/doc/scipy/",
    "sklearn": "https://scikit-learn.org/stable/",
    "matplotlib": "https://matplotlib.org/stable/",
    "joblib": "https://joblib.readthedocs.io/en/stable/",
}


def _reachable(url, timeout=5.0):
    try:
        request = urllib.request.Request(url + "objects.inv", method="HEAD")
        with urllib.request.urlopen(request, timeout=timeout):
            return True
    except Exception:
        return False


if os.environ.get("SKLEARN_TPGMR_DOCS_OFFLINE"):
    _online = {}
else:
    with ThreadPoolExecutor(len(_INTERSPHINX)) as pool:
        _online = dict(zip(_INTERSPHINX, pool.map(_reachable, _INTERSPHINX.values()), strict=True))
intersphinx_mapping = {name: (url, None) for name, url in _INTERSPHINX.items() if _online.get(name)}
intersphinx_timeout = 10  # a reachable site that then stalls must not hang the build
if len(intersphinx_mapping) < len(_INTERSPHINX):
    missing = sorted(set(_INTERSPHINX) - set(intersphinx_mapping))
    print(f"[sklearn_tpgmr docs] intersphinx off for unreachable sites: {', '.join(missing)}")

# -- linkcheck ----------------------------------------------------------------------------------
# CI runs ``sphinx-build -b linkcheck`` for the internal links (files, labels) only: external
# sites may be unreachable from where the docs are built. .ci/check_links.py checks the anchors of
# the built HTML (the "[source]" links included).
linkcheck_ignore = [r"https?://", r"mailto:"]

# -- sphinx-gallery -----------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "gallery_order.GalleryOrder",
    "backreferences_dir": "gen_modules/backreferences",
    "doc_module": ("sklearn_tpgmr",),
    "reference_url": {"sklearn_tpgmr": None},
    "remove_config_comments": True,
    "show_memory": False,
    "min_reported_time": 1,
    "matplotlib_animations": False,
}

# -- the API reference, generated from the package's exports -------------------------------------
API_PAGE = HERE / "api.rst"
DOCUMENTED = {}  # id(obj) -> the dotted name it is documented under
STUB_DIR = HERE / "gen_modules"

_API_INTRO = """\
.. This file is written by docs/conf.py at every build; edit conf.py, not this file.

.. _api:

=============
API reference
=============

Every public name of :mod:`sklearn_tpgmr`, listed from the package's ``__all__`` and those of its
public submodules when the documentation was built. A name is documented once, under the shortest
path that exports it: ``sklearn_tpgmr.TPGMR`` rather than ``sklearn_tpgmr.regression.TPGMR``.
"""


def _public_modules(package):
    """The package, then its public submodules (no path component starting with ``_``)."""
    yield package
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        try:
            yield importlib.import_module(info.name)
        except ImportError as exc:  # an optional dependency is missing here
            print(f"[sklearn_tpgmr docs] {info.name} left out of the API reference: {exc}")


def _data_exports(module):
    """Constants a module's ``__all__`` exports (not classes, functions, modules or dunders)."""
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if name.startswith("__") or inspect.ismodule(obj) or callable(obj):
            continue
        yield name, obj


def _doc_comment(obj):
    """The ``#:`` comment above the assignment that defined ``obj``, in any package module."""
    for modname, module in sorted(sys.modules.items()):
        if not modname.startswith("sklearn_tpgmr") or module is None:
            continue
        for attr, value in vars(module).items():
            if value is obj and not attr.startswith("__"):
                try:
                    docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
                except Exception:  # no source (frozen, compiled): no comment
                    continue
                if ("", attr) in docs:
                    return [line for line in docs["", attr] if line.strip()]
    return []


def _exports(module):
    """Classes and functions a module exports, in the order of its ``__all__``."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [
            name
            for name, obj in vars(module).items()
            if not name.startswith("_") and getattr(obj, "__module__", None) == module.__name__
        ]
    for name in names:
        obj = getattr(module, name, None)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            yield name, obj


def _summary(module):
    doc = inspect.getdoc(module) or ""
    return doc.strip().split("\n\n")[0].replace("\n", " ")


def write_api_page():
    """Write ``api.rst``: one section per public module with an autosummary table."""
    modules = list(_public_modules(sklearn_tpgmr))
    owner = {}  # id(obj) -> the module with the shortest dotted path exporting it
    for module in sorted(modules, key=lambda m: m.__name__.count(".")):
        for _, obj in (*_exports(module), *_data_exports(module)):
            owner.setdefault(id(obj), module)
    sections = []
    for module in modules:
        classes, functions = [], []
        for name, obj in _exports(module):
            if owner[id(obj)] is not module:
                continue
            DOCUMENTED[id(obj)] = f"{module.__name__}.{name}"
            (classes if inspect.isclass(obj) else functions).append(name)
        constants = [(n, o) for n, o in _data_exports(module) if owner.get(id(o)) is module]
        if not classes and not functions and not constants:
            continue
        title = f":mod:`{module.__name__}`"
        lines = [title, "=" * len(title), "", f".. automodule:: {module.__name__}"]
        lines += ["   :no-members:", "   :no-inherited-members:", ""]
        lines += [f".. currentmodule:: {module.__name__}", ""]
        # Stubs use _templates/autosummary/{class,function}.rst, autosummary's default names.
        for names in (classes, functions):
            if names:
                lines += [".. autosummary::", "   :toctree: gen_modules/", ""]
                lines += [*(f"   {name}" for name in names), ""]
        for name, obj in constants:
            DOCUMENTED[id(obj)] = f"{module.__name__}.{name}"
            lines += [f".. py:data:: {name}", f"   :type: {type(obj).__name__}", ""]
            lines += [*(f"   {line}" for line in _doc_comment(obj)), ""]
        sections.append("\n".join(lines))
    text = _API_INTRO + "\n\n" + "\n\n".join(sections) + "\n"
    if not API_PAGE.exists() or API_PAGE.read_text() != text:
        API_PAGE.write_text(text)
    # Stubs of names that no longer exist would be orphan pages: regenerate them all.
    for stub in STUB_DIR.glob("*.rst"):
        stub.unlink()


write_api_page()
