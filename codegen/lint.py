"""Compile an export and the hand-written C around it with clang's conversion warnings.

:data:`CONVERSION_FLAGS` (``-Wall -Wextra -Wconversion -Wdouble-promotion``, on top of
``-std=c99 -pedantic``) are the conversion warnings every unit must be free of; :func:`clang_units` lists every C
translation unit quadsym writes or ships, each with the defines and target it is built
with:

* the export: ``<prefix>_ctrl.c`` (the templates) and ``<prefix>_ctrl_casadi.c``
  (CasADi's code after :mod:`quadsym_codegen.postprocess`), for the host and for the
  Cortex-M4F (``--target=thumbv7em-none-eabihf``, newlib's headers), where ``long``
  and ``size_t`` are 32 bits and other conversions can appear;
* the hand-written programs: ``codegen/c/harness.c`` and ``codegen/ctest/ctrl_test.c``
  (host), ``codegen/c/m4_main.c`` and ``codegen/c/m4_run.c`` (M4F).

:func:`clang_warnings` compiles them all with ``-Werror`` (none is exempt: the
generated file is warning-free after ``explicit_truth_tests``) and returns the
diagnostics of each unit, empty when clean.  ``python -m quadsym_codegen.lint [EXPORT_DIR]``
prints them for a double and a float export (or for EXPORT_DIR).
"""
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from quadsym import toolchain

from .build import BuildError, harness_defines
from .export import Export, export_c, load_export

CLANG = "clang"
#: The language, the conversion warnings, every diagnostic (not the first 20) and clang's
#: target for the Cortex-M4F of codegen/cross.py (quadsym.toolchain.PROFILES); newlib's headers.
BASE_FLAGS = toolchain.PROFILES["lint"]
CONVERSION_FLAGS = toolchain.PROFILES["lint_warnings"]
REPORT_FLAGS = toolchain.PROFILES["lint_report"]
M4_FLAGS = toolchain.PROFILES["lint_embedded"]
NEWLIB_SYSROOT = Path("/usr/lib/arm-none-eabi")
C_DIR = Path(__file__).with_name("c")
CTEST = Path(__file__).with_name("ctest") / "ctrl_test.c"


@dataclass(frozen=True)
class Unit:
    """One translation unit: its source, where it runs ("host" or "m4f") and its flags.

    Parameters
    ----------
    source : pathlib.Path
        The C file.
    target : "host" or "m4f"
        Built for this machine, or for the Cortex-M4F (:data:`M4_FLAGS`).
    flags : tuple of str
        Include paths, defines, target and optimisation flags of this unit (the warning
        flags are added by :func:`compile_unit`).
    """

    source: Path
    target: str
    flags: tuple

    @property
    def name(self):
        return f"{self.source.name} ({self.target})"


def clang():
    """The clang executable's name; raises :class:`BuildError` when it is not on PATH.

    Returns
    -------
    str
        ``CLANG`` (``"clang"``), a name looked up on PATH.
    """
    if shutil.which(CLANG) is None:
        raise BuildError(f"{CLANG} not found (apt-get install clang; .ci/run installs it)")
    return CLANG


def _m4_vectors(export, build_dir):
    """A small QS_VECTORS header for m4_run.c (the one codegen/cross.py writes)."""
    from .cross import EMULATOR_TOLERANCE, _vectors_header
    path = Path(build_dir) / "m4_vectors.h"
    path.write_text(_vectors_header(export, 3, 7, EMULATOR_TOLERANCE[export.options.precision]))
    return path


def clang_units(export, build_dir):
    """Every C unit of ``export`` and of the hand-written programs, with its flags.

    Parameters
    ----------
    export : Export
        The export whose two sources are listed (host and M4F) with the hand-written C.
    build_dir : path
        Where the small ``m4_vectors.h`` that ``m4_run.c`` includes is written.

    Returns
    -------
    list of Unit
        The export's sources for both targets, then harness.c, ctrl_test.c (host),
        m4_main.c and m4_run.c (M4F).
    """
    inc = ("-I", str(export.out_dir))
    defs = tuple(harness_defines(export.prefix))
    m4 = (*M4_FLAGS, f"--sysroot={NEWLIB_SYSROOT}", "-Os")
    vectors = _m4_vectors(export, build_dir)
    units = []
    for src in export.sources:
        units.append(Unit(src, "host", (*inc, "-O2")))
        units.append(Unit(src, "m4f", (*inc, *m4)))
    units += [
        Unit(C_DIR / "harness.c", "host", (*inc, *defs, "-O2")),
        Unit(CTEST, "host", (*inc, *defs, "-O2")),
        Unit(C_DIR / "m4_main.c", "m4f", (*inc, *defs, *m4)),
        Unit(C_DIR / "m4_run.c", "m4f", (*inc, *defs, '-DQS_VECTORS="m4_vectors.h"',
                                          "-I", str(vectors.parent), *m4)),
    ]
    return units


def compile_unit(unit, build_dir, warnings=CONVERSION_FLAGS, werror=True):
    """Compile one unit; returns clang's diagnostics (stderr), '' when clean.

    Raises :class:`BuildError` when it does not compile for another reason than a
    warning made an error (a missing header, a syntax error).

    Parameters
    ----------
    unit : Unit
        The translation unit.
    build_dir : path
        Where the object file goes.
    warnings : sequence of str
        Warning flags (default :data:`CONVERSION_FLAGS`).
    werror : bool
        Add ``-Werror`` (warnings fail the compilation).

    Returns
    -------
    str
        clang's diagnostics, empty when the unit is clean.
    """
    obj = Path(build_dir) / f"{unit.source.stem}_{unit.target}.o"
    cmd = [clang(), *BASE_FLAGS, *REPORT_FLAGS, *warnings, *(["-Werror"] if werror else []),
           *unit.flags, "-c", str(unit.source), "-o", str(obj)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0 and not re.search(r"error: .*\[-W", res.stderr):
        raise BuildError(f"{' '.join(cmd)} failed:\n{res.stderr[-4000:]}")
    return res.stderr


def clang_warnings(export, build_dir=None, warnings=CONVERSION_FLAGS):
    """``{unit name: diagnostics}`` for every unit of :func:`clang_units` (-Werror).

    Parameters
    ----------
    export : Export or path
        The export, or the directory :func:`quadsym_codegen.export.export_c` wrote.
    build_dir : path, optional
        Where the objects go (a new temporary directory if omitted).
    warnings : sequence of str
        Warning flags (default :data:`CONVERSION_FLAGS`).

    Returns
    -------
    dict of str to str
        :attr:`Unit.name` -> clang's diagnostics (empty when clean).
    """
    if not isinstance(export, Export):
        export = load_export(export)
    build_dir = Path(build_dir) if build_dir is not None else Path(
        tempfile.mkdtemp(prefix=f"{export.prefix}_lint_"))
    build_dir.mkdir(parents=True, exist_ok=True)
    return {u.name: compile_unit(u, build_dir, warnings) for u in clang_units(export, build_dir)}


def main(argv=None):
    """Print clang's verdict per unit (``python -m quadsym_codegen.lint [EXPORT_DIR]``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): an optional export directory,
        else a double and a float export are made.

    Returns
    -------
    int
        Exit code: 1 if any unit has warnings, else 0.
    """
    argv = sys.argv[1:] if argv is None else argv
    flags = " ".join((*BASE_FLAGS, *CONVERSION_FLAGS, "-Werror"))
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        exports = [load_export(argv[0])] if argv else [
            export_c(Path(tmp, p), precision=p, vectors=False) for p in ("double", "float")]
        for exp in exports:
            print(f"clang {flags}: {exp.options.precision} export {exp.out_dir}")
            for name, diag in clang_warnings(exp, Path(tmp, "b", exp.options.precision)).items():
                print(f"  {name:28} {'clean' if not diag else 'WARNINGS'}")
                if diag:
                    bad += 1
                    print(diag)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
