"""Cross-compile an export for a Cortex-M4F and measure flash and RAM (arm-none-eabi-size).

Flags: ``-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os`` with the
strict warning flags, ``-ffunction-sections -fdata-sections`` and ``--gc-sections``.
Two figures: the export's own objects (``size`` of the two .o files: what the
controller adds) and a linked image (``codegen/c/m4_main.c`` + newlib's libm/libc,
``nosys.specs``).  Stack use of ``_ctrl_step`` comes from ``-fstack-usage``.
The FPv4-SP unit has single precision only: a double export runs on software
floating point (``__aeabi_d*`` calls), which :func:`soft_double_calls` shows.

:func:`run_on_emulator` also *executes* an export on an emulated Cortex-M4F (QEMU's
``mps2-an386``; ``codegen/c/m4_run.c`` with ``m4_run.ld``): the step over fixed inputs
from the Python reference, memory carried, compared on the target through semihosting.
QEMU is not cycle-accurate, so this checks the arithmetic on the target (newlib's libm,
the FPv4-SP unit, soft double), not its speed.

``python -m quadsym_codegen.cross [EXPORT_DIR]`` prints the table for double and float and the
emulator runs.
"""
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from quadsym import toolchain

from .build import BuildError, FLOAT_FLAGS, STRICT_FLAGS, harness_defines
from .build import _run as _build_run
from .export import Export, export_c, load_export

ARM_CC = "arm-none-eabi-gcc"
ARM_SIZE = "arm-none-eabi-size"
ARM_NM = "arm-none-eabi-nm"
#: The M4F's flags and the size-optimised sections (quadsym.toolchain.PROFILES).
CPU_FLAGS = toolchain.PROFILES["embedded"]
SIZE_FLAGS = toolchain.PROFILES["embedded_size"]
M4_MAIN = Path(__file__).with_name("c") / "m4_main.c"
M4_RUN = Path(__file__).with_name("c") / "m4_run.c"
M4_RUN_LD = Path(__file__).with_name("c") / "m4_run.ld"
QEMU = "qemu-system-arm"
#: ``|w_C^2 - w_py^2| / omega_max^2`` accepted on the target: the stated float tolerance, and
#: for double 1e-12 (newlib's exp/log are not glibc's, so not bit-identical there).
EMULATOR_TOLERANCE = {"float": 1e-5, "double": 1e-12}


def available():
    """True if the cross compiler and its size/nm tools are on PATH.

    Returns
    -------
    bool
        Whether ``ARM_CC``, ``ARM_SIZE`` and ``ARM_NM`` are all found on PATH.
    """
    return all(shutil.which(t) for t in (ARM_CC, ARM_SIZE, ARM_NM))


def _run(cmd):
    """One cross-compiler, linker, size or nm command (quadsym.toolchain.run_compiler); its stdout."""
    return _build_run(cmd).stdout


def _size(paths):
    """{path name: (text, data, bss)} from Berkeley-format arm-none-eabi-size."""
    out = _run([ARM_SIZE, *paths])
    rows = {}
    for line in out.splitlines()[1:]:
        f = line.split()
        rows[Path(f[5]).name] = (int(f[0]), int(f[1]), int(f[2]))
    return rows


def cortex_m4(export, build_dir):
    """Build ``export`` for the M4F; returns a dict of sizes (bytes) and symbol facts.

    Parameters
    ----------
    export : Export or path
        The export, or the directory :func:`quadsym_codegen.export.export_c` wrote.
    build_dir : path
        Where the objects, ``.su`` stack reports and the linked image go (created).

    Returns
    -------
    dict
        ``objects_flash``, ``objects_ram`` (the export's objects), ``image_flash``,
        ``image_ram``, ``image_text``, ``image_data``, ``image_bss`` (the linked image),
        ``step_stack`` and ``stack_frames`` (all in bytes); ``precision``,
        ``undefined`` (symbols the objects need), ``soft_double`` (``__aeabi_d*``
        helpers in the image) and ``double_libm`` (double libm functions called).

    Raises
    ------
    BuildError
        A cross-compiler, linker, size or nm command failed.
    """
    if not isinstance(export, Export):
        export = load_export(export)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    flags = [*STRICT_FLAGS, *FLOAT_FLAGS, *CPU_FLAGS, *SIZE_FLAGS, "-fstack-usage"]
    objs = []
    for src in export.sources:
        obj = build_dir / (src.stem + ".o")
        _run([ARM_CC, *flags, "-I", export.out_dir, "-c", src, "-o", obj])
        objs.append(obj)
    main_obj = build_dir / "m4_main.o"
    _run([ARM_CC, *flags, *harness_defines(export.prefix), "-I", export.out_dir, "-c", M4_MAIN,
          "-o", main_obj])
    elf = build_dir / "m4_image.elf"
    _run([ARM_CC, *CPU_FLAGS, "--specs=nosys.specs", "-Wl,--gc-sections", main_obj, *objs,
          "-lm", "-o", elf])
    sizes = _size([*objs, elf])
    text = sum(sizes[o.name][0] for o in objs)
    data = sum(sizes[o.name][1] for o in objs)
    bss = sum(sizes[o.name][2] for o in objs)
    et, ed, eb = sizes[elf.name]
    stack = {}
    for su in build_dir.glob("*.su"):
        for line in su.read_text().splitlines():
            m = re.match(r".*:(\w+)\s+(\d+)\s+(\w+)", line)
            if m:
                stack[m.group(1)] = int(m.group(2))
    undefined = sorted({ln.split()[-1] for ln in _run([ARM_NM, "-u", *objs]).splitlines()
                        if ln.strip() and not ln.endswith(":")})
    elf_syms = set(re.findall(r"\s[TtWw]\s(\S+)", _run([ARM_NM, elf])))
    step_stack = stack.get(export.symbol("step"), 0) + stack.get(f"{export.prefix}_ctrl_casadi", 0) \
        + max(stack.get(f"{export.prefix}_ctrl_casadi_f0", 0), 0)
    return {
        "precision": export.options.precision,
        "objects_flash": text + data, "objects_ram": data + bss,
        "image_flash": et + ed, "image_ram": ed + eb,
        "image_text": et, "image_data": ed, "image_bss": eb,
        "step_stack": step_stack, "stack_frames": stack,
        "undefined": undefined,
        "soft_double": sorted(s for s in elf_syms if s.startswith("__aeabi_d")),
        "double_libm": sorted(s for s in undefined if s in DOUBLE_LIBM),
    }


def emulator_available():
    """True if the cross tools (:func:`available`) and ``qemu-system-arm`` are on PATH.

    Returns
    -------
    bool
        Whether :func:`run_on_emulator` (the Cortex-M4F under QEMU) can run here.
    """
    return available() and shutil.which(QEMU) is not None


def _vectors_header(export, n, seed, tol):
    """C arrays of n inputs and the Python reference's rotor speeds (memory carried)."""
    from quadsym.theta import CONTROLLER_THETA_NAMES
    from .vectors import random_inputs, reference_run, representable
    prec = export.options.precision
    X, R = random_inputs(n, seed=seed)
    X, R = representable(X, prec), representable(R, prec)
    # the export's own function and parameter defaults (what the image's init loads)
    W = reference_run(export.function, X, R, representable(export.theta, prec))[0]
    suffix = "f" if prec == "float" else ""

    def rows(a, lit):
        return ",\n".join("  {" + ", ".join(lit(v) for v in row) + "}" for row in a)
    real = f"{export.prefix}_real"
    omega_max = float(export.theta[CONTROLLER_THETA_NAMES.index("omega_max")])
    return (f"#define QS_NV {n}\n#define QS_OMEGA_MAX {omega_max!r}\n"
            f"#define QS_TOL_E12 {tol * 1e12!r}\n"
            f"static const {real} qs_state[QS_NV][13] = {{\n{rows(X, lambda v: repr(float(v)) + suffix)}\n}};\n"
            f"static const {real} qs_ref[QS_NV][3] = {{\n{rows(R, lambda v: repr(float(v)) + suffix)}\n}};\n"
            f"static const double qs_w_expected[QS_NV][4] = {{\n{rows(W, lambda v: repr(float(v)))}\n}};\n")


def run_on_emulator(export, build_dir, n=300, seed=7, timeout=300, tolerance=None):
    """Build ``export`` for the M4F with ``m4_run.c``, run it in QEMU (mps2-an386).

    Returns ``{"steps", "rc_bad", "max_err", "tolerance", "passed", "output"}``; max_err
    is ``max |w_C^2 - w_py^2| / omega_max^2`` over the n steps, computed on the target.

    Parameters
    ----------
    export : Export or path
        The export, or the directory :func:`quadsym_codegen.export.export_c` wrote.
    build_dir : path
        Where the vector header, objects and ``m4_run.elf`` go (created).
    n : int
        Number of steps (random inputs of :func:`quadsym_codegen.vectors.random_inputs`).
    seed : int
        Seed of those inputs.
    timeout : float
        Seconds QEMU may run before the run is a :class:`BuildError` (s).
    tolerance : float, optional
        Largest accepted ``|w_C^2 - w_py^2| / omega_max^2`` (dimensionless); default
        :data:`EMULATOR_TOLERANCE` of the export's precision.

    Returns
    -------
    dict
        ``steps`` (int), ``rc_bad`` (steps with an unexpected return code), ``max_err``
        (dimensionless, NaN if non-finite), ``tolerance``, ``passed`` (bool: QEMU's exit
        code 0) and ``output`` (the result line).

    Raises
    ------
    BuildError
        The build failed, QEMU timed out, or it printed no result line.
    """
    if not isinstance(export, Export):
        export = load_export(export)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    tol = EMULATOR_TOLERANCE[export.options.precision] if tolerance is None else tolerance
    (build_dir / "m4_vectors.h").write_text(_vectors_header(export, n, seed, tol))
    flags = [*STRICT_FLAGS, *FLOAT_FLAGS, *CPU_FLAGS, *SIZE_FLAGS]
    objs = []
    for src in [*export.sources, M4_RUN]:
        obj = build_dir / (src.stem + "_run.o")
        _run([ARM_CC, *flags, *harness_defines(export.prefix), '-DQS_VECTORS="m4_vectors.h"',
              "-I", export.out_dir, "-I", build_dir, "-c", src, "-o", obj])
        objs.append(obj)
    elf = build_dir / "m4_run.elf"
    _run([ARM_CC, *CPU_FLAGS, "-nostartfiles", "--specs=nosys.specs", "-T", M4_RUN_LD,
          "-Wl,--gc-sections", *objs, "-lm", "-lc", "-lgcc", "-o", elf])
    cmd = [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise BuildError(f"{' '.join(cmd)}: no result within {timeout} s") from None
    out = res.stdout + res.stderr   # where QEMU writes semihosting output varies
    m = re.search(r"m4 steps (\d+) rc_bad (\d+) max_err_e12 (\S+)", out)
    if not m:
        raise BuildError(f"{' '.join(cmd)}: no result (exit {res.returncode}):\n"
                         f"{res.stdout[-2000:]}{res.stderr[-2000:]}")
    err = float("nan") if m.group(3) == "nan" else int(m.group(3)) * 1e-12
    return {"steps": int(m.group(1)), "rc_bad": int(m.group(2)), "max_err": err,
            "tolerance": tol,
            "passed": res.returncode == 0, "output": m.group(0)}


DOUBLE_LIBM = {"pow", "sqrt", "sin", "cos", "sincos", "asin", "atan2", "fmin", "fmax", "fabs",
               "exp", "log", "tan", "acos", "atan", "log1p", "expm1", "hypot", "cbrt"}


def soft_double_calls(result):
    """The software double-precision helpers (``__aeabi_d*``) an M4F image links.

    Parameters
    ----------
    result : dict
        What :func:`cortex_m4` returned.

    Returns
    -------
    list of str
        Sorted ``__aeabi_d*`` symbols of the linked image (empty for a float export
        that needs no soft double).
    """
    return result["soft_double"]


def main(argv=None):
    """Print the Cortex-M4F size table and the emulator runs (``python -m quadsym_codegen.cross``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): an optional export directory, else a double and a float export are made.

    Returns
    -------
    int
        Exit code: 1 if the cross compiler is missing, else 0.
    """
    argv = sys.argv[1:] if argv is None else argv
    if not available():
        print(f"{ARM_CC} not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        print("Cortex-M4F (-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os), bytes")
        print(f"{'precision':9}  {'ctrl flash':>10} {'ctrl RAM':>8}  {'image flash':>11} "
              f"{'image RAM':>9}  {'step stack':>10}  soft-double calls")
        for prec in ("double", "float"):
            exp = export_c(Path(tmp, prec), precision=prec, vectors=False) if not argv else \
                load_export(argv[0])
            r = cortex_m4(exp, Path(tmp, prec, "m4"))
            print(f"{r['precision']:9}  {r['objects_flash']:>10} {r['objects_ram']:>8}  "
                  f"{r['image_flash']:>11} {r['image_ram']:>9}  {r['step_stack']:>10}  "
                  f"{len(r['soft_double'])}")
            if argv:
                break
        if emulator_available():
            for prec in ("double", "float"):
                exp = export_c(Path(tmp, f"q_{prec}"), precision=prec, vectors=False)
                r = run_on_emulator(exp, Path(tmp, f"q_{prec}", "m4"), n=1000)
                print(f"{prec:9}  on QEMU mps2-an386 (Cortex-M4F), {r['steps']} steps vs the Python "
                      f"reference: max |w_C^2 - w_py^2| / omega_max^2 = {r['max_err']:.2g} "
                      f"(tolerance {r['tolerance']:g}), bad return codes {r['rc_bad']}: "
                      f"{'PASS' if r['passed'] else 'FAIL'}")
        else:
            print(f"{QEMU} not found: the images are not executed (apt-get install qemu-system-arm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
