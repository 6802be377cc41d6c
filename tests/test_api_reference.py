"""The API reference covers the API: every public module has an ``automodule`` in docs/api.rst.

The modules are discovered from the source tree, not listed here: every ``.py`` file of the
packages of pyproject.toml (``quadsym`` with ``quadsym.campaign``, ``quadsym_codegen`` from
``codegen/``, ``quadsym_analysis`` from ``analysis/``) in a folder with an ``__init__.py``,
whose name and whose package names do not start with ``_`` (``__init__.py`` is its package).
A module added to the tree fails the first test until the reference documents it, and an
``automodule`` of a module that was removed or renamed fails the second (Sphinx would only
warn).  The reference is docs/api.rst and every file it pulls in (``.. include::`` or a
``toctree`` entry).  Nothing is imported: the rst and the tree are read as text.
"""
import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:                                   # pragma: no cover - the tomli dependency of 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
REFERENCE = DOCS / "api.rst"

_AUTOMODULE = re.compile(r"^[ \t]*\.\. automodule::[ \t]*(\S+)[ \t]*$", re.M)
_INCLUDE = re.compile(r"^[ \t]*\.\. include::[ \t]*(\S+)[ \t]*$", re.M)
_TOCTREE = re.compile(r"^([ \t]*)\.\. toctree::.*\n((?:\1[ \t]+.*\n|[ \t]*\n)*)", re.M)


def package_dirs(root=ROOT):
    """``{top-level package name: its folder}`` of pyproject.toml (``package-dir`` applied)."""
    tool = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    where = tool.get("package-dir", {})
    return {name: root / where.get(name, name) for name in tool["packages"] if "." not in name}


def public_modules(packages):
    """``{dotted module name: source file}`` of every public module under ``packages``
    (``{package name: folder}``), as ``pkgutil.walk_packages`` would find them: folders are
    entered only if they have an ``__init__.py``, and no part of a name starts with ``_``."""
    found = {}

    def walk(folder, dotted):
        if not (folder / "__init__.py").is_file():
            return
        found[dotted] = folder / "__init__.py"
        for path in sorted(folder.iterdir()):
            if path.name.startswith("_"):
                continue
            if path.is_dir():
                walk(path, f"{dotted}.{path.name}")
            elif path.suffix == ".py" and path.stem.isidentifier():
                found[f"{dotted}.{path.stem}"] = path

    for name, folder in packages.items():
        walk(folder, name)
    return found


def _pulled_in(text, here):
    """The rst files ``text`` (a file in folder ``here``) includes or lists in a toctree."""
    names = list(_INCLUDE.findall(text))
    for _, body in _TOCTREE.findall(text):
        for line in body.splitlines():
            entry = line.strip()
            if entry and not entry.startswith(":"):
                names.append(re.sub(r"^.*<(.+)>$", r"\1", entry))    # "Title <target>"
    out = []
    for name in names:
        path = (DOCS / name.lstrip("/")) if name.startswith("/") else here / name
        path = path if path.suffix else path.with_suffix(".rst")
        if path.suffix == ".rst" and path.is_file():
            out.append(path)
    return out


def references(start=REFERENCE):
    """``[(module, rst file)]`` of every ``automodule`` in ``start`` and the rst files it
    pulls in (recursively, each file once), in reading order."""
    out, seen, todo = [], set(), [start]
    while todo:
        path = todo.pop(0)
        if path in seen:
            continue
        seen.add(path)
        text = path.read_text()
        out += [(m, path) for m in _AUTOMODULE.findall(text)]
        todo += _pulled_in(text, path.parent)
    return out


def _where(path, root=ROOT):
    return path.relative_to(root) if path.is_relative_to(root) else path


def missing(modules, refs):
    """Public modules that no ``automodule`` documents, with their source file."""
    documented = {m for m, _ in refs}
    return [f"{m} ({_where(p)})" for m, p in sorted(modules.items()) if m not in documented]


def dangling(modules, refs):
    """``automodule`` targets that are not a public module of the tree."""
    return [f"{m} (in {_where(p)})" for m, p in refs if m not in modules]


def duplicated(refs):
    """Modules with more than one ``automodule`` (Sphinx: duplicate object descriptions)."""
    names = [m for m, _ in refs]
    return sorted({m for m in names if names.count(m) > 1})


def test_the_tree_has_the_three_packages():
    """The discovery finds what the reference is about (a walk of the wrong folder would
    find nothing and pass the coverage test vacuously)."""
    modules = public_modules(package_dirs())
    for name in ("quadsym", "quadsym.params", "quadsym.campaign", "quadsym.campaign.spec",
                 "quadsym_codegen", "quadsym_codegen.export", "quadsym_analysis",
                 "quadsym_analysis.lyapunov"):
        assert name in modules, name
    assert not [m for m in modules if any(part.startswith("_") for part in m.split("."))]
    assert len(modules) > 90


def test_every_public_module_is_in_the_reference():
    bad = missing(public_modules(package_dirs()), references())
    assert not bad, ("public modules with no `.. automodule::` in docs/api.rst (add a section "
                     "in the group a reader would look in):\n  " + "\n  ".join(bad))


def test_the_reference_names_only_modules_that_exist():
    bad = dangling(public_modules(package_dirs()), references())
    assert not bad, ("`.. automodule::` of a module that is not a public module of the tree "
                     "(removed, renamed or private?):\n  " + "\n  ".join(bad))


def test_no_module_is_documented_twice():
    assert duplicated(references()) == []


def test_the_checks_catch_a_gap_a_ghost_and_a_duplicate(tmp_path):
    """The negative control, on a small tree: a module left out, one in a subpackage, a
    private module and a folder without ``__init__.py`` (both not public), an ``automodule``
    of a module that does not exist, one inside an included file, and one written twice."""
    pkg = tmp_path / "src"
    for rel in ("__init__.py", "a.py", "b.py", "_private.py", "sub/__init__.py", "sub/c.py",
                "data/d.py", "_hidden/__init__.py", "_hidden/e.py"):
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text('"""x"""\n')
    modules = public_modules({"pkg": pkg})
    assert sorted(modules) == ["pkg", "pkg.a", "pkg.b", "pkg.sub", "pkg.sub.c"]
    (tmp_path / "api.rst").write_text(
        "API\n===\n\n.. automodule:: pkg\n   :no-members:\n\n.. automodule:: pkg.a\n\n"
        ".. automodule:: pkg.gone\n\n.. include:: api_more.rst\n\n"
        ".. toctree::\n   :maxdepth: 1\n\n   More <api_toc>\n")
    (tmp_path / "api_more.rst").write_text(".. automodule:: pkg.sub\n\n.. automodule:: pkg.a\n")
    (tmp_path / "api_toc.rst").write_text("Toc\n===\n\n.. automodule:: pkg.sub.c\n")
    refs = references(tmp_path / "api.rst")
    assert [m for m, _ in refs] == ["pkg", "pkg.a", "pkg.gone", "pkg.sub", "pkg.a", "pkg.sub.c"]
    assert [m.split()[0] for m in missing(modules, refs)] == ["pkg.b"]
    assert [m.split()[0] for m in dangling(modules, refs)] == ["pkg.gone"]
    assert duplicated(refs) == ["pkg.a"]
