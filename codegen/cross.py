"""Cross-compile an export for a Cortex-M4F and measure flash and RAM (arm-none-eabi-size).

Flags: ``-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os`` with the
strict warning flags, ``-ffunction-sections -fdata-sections`` and ``--gc-sections``.
Two figures: the export's own objects (``size`` of the two .o files: what the
controller adds) and a linked image (``codegen/c/m4_main.c`` + newlib's libm/libc,
``nosys.specs``).  Stack use of ``_ctrl_step`` comes from ``-fstack-usage``.
The FPv4-SP unit has single precision only: a double export runs on software
floating point (``__aeabi_d*`` calls), which :func:`soft_double_calls` shows.

``python -m codegen.cross [EXPORT_DIR]`` prints the table for double and float.
"""
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .build import BuildError, FLOAT_FLAGS, STRICT_FLAGS, harness_defines
from .export import Export, export_c, load_export

ARM_CC = "arm-none-eabi-gcc"
ARM_SIZE = "arm-none-eabi-size"
ARM_NM = "arm-none-eabi-nm"
CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
M4_MAIN = Path(__file__).with_name("c") / "m4_main.c"


def available():
    """True if the cross compiler and its size/nm tools are on PATH."""
    return all(shutil.which(t) for t in (ARM_CC, ARM_SIZE, ARM_NM))


def _run(cmd):
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"{' '.join(map(str, cmd))} failed:\n{res.stderr[-4000:]}")
    return res.stdout


def _size(paths):
    """{path name: (text, data, bss)} from Berkeley-format arm-none-eabi-size."""
    out = _run([ARM_SIZE, *paths])
    rows = {}
    for line in out.splitlines()[1:]:
        f = line.split()
        rows[Path(f[5]).name] = (int(f[0]), int(f[1]), int(f[2]))
    return rows


def cortex_m4(export, build_dir):
    """Build ``export`` for the M4F; returns a dict of sizes (bytes) and symbol facts."""
    if not isinstance(export, Export):
        export = load_export(export)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    flags = [*STRICT_FLAGS, *FLOAT_FLAGS, *CPU_FLAGS, "-Os", "-ffunction-sections",
             "-fdata-sections", "-fstack-usage"]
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
    step_stack = stack.get(f"{export.prefix}_ctrl_step", 0) + stack.get(f"{export.prefix}_ctrl_casadi", 0) \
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


DOUBLE_LIBM = {"pow", "sqrt", "sin", "cos", "sincos", "asin", "atan2", "fmin", "fmax", "fabs",
               "exp", "log", "tan", "acos", "atan", "log1p", "expm1", "hypot", "cbrt"}


def soft_double_calls(result):
    return result["soft_double"]


def main(argv=None):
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
