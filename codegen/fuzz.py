"""Fuzz the exported controller under AddressSanitizer and UndefinedBehaviorSanitizer.

``codegen/c/fuzz.c`` writes hostile values (random bit patterns, +-1e+-300, NaN, +-Inf,
subnormals, -0, 0, scaled good values) into every parameter field and into the memory,
alternating with the good parameters and good or bad states, and checks after every
step the header's promises: finite, non-negative rotor speeds never above the accepted
omega_max, and no latch (at most one rejected step once good parameters and a good state
return).  Sanitizers: ``address``, ``undefined`` and ``float-divide-by-zero`` (a division
by zero would trap on a target with floating-point traps enabled), every report fatal.

    python -m quadsym_codegen.fuzz [--steps N] [--seed S] [--precision double|float] [--export DIR]
"""
import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from quadsym import toolchain
from quadsym.defaults import SEED

from .build import BuildError, STRICT_FLAGS, _run, compiler, harness_defines
from .export import Export, export_c, load_export

FUZZ = Path(__file__).with_name("c") / "fuzz.c"
#: The sanitizers, every report fatal (exit code != 0 at the first one).
SANITIZE = toolchain.PROFILES["sanitize"]


def build_fuzzer(export, build_dir):
    """Compile ``fuzz.c`` with ``export`` under the sanitizers; the program's path.

    Parameters
    ----------
    export : Export or path
        The export (or its directory).
    build_dir : path
        Where the program goes.

    Returns
    -------
    pathlib.Path
        The fuzz program.

    Raises
    ------
    BuildError
        The compiler failed (for example, no sanitizer runtime installed).
    """
    if not isinstance(export, Export):
        export = load_export(export)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    exe = build_dir / f"{export.prefix}_fuzz"
    _run([compiler(), *STRICT_FLAGS, "-O1", "-g", *SANITIZE, *harness_defines(export.prefix),
          "-I", export.out_dir, FUZZ, *export.sources, "-o", exe, "-lm"])
    return exe


def run_fuzzer(exe, steps, seed=SEED):
    """Run the fuzz program; its counts as a dict, and its stderr.

    Parameters
    ----------
    exe : path
        The program of :func:`build_fuzzer`.
    steps : int
        Controller steps (>= 1).
    seed : int
        Seed of the hostile writes (>= 0).

    Returns
    -------
    counts : dict
        ``steps``, ``good_steps``, ``param_writes``, ``mem_writes``, ``bad_states``,
        ``worst_latch``, ``mem_resets``, ``violations``, ``rc0`` ... ``rc7`` (int), and
        ``returncode`` (0 when every check held; a sanitizer report gives another code).
    stderr : str
        The program's and the sanitizers' messages.

    Raises
    ------
    ValueError
        If ``steps`` < 1 or ``seed`` < 0.
    """
    if int(steps) < 1:
        raise ValueError(f"steps = {steps!r} must be >= 1")
    if int(seed) < 0:
        raise ValueError(f"seed = {seed!r} must be >= 0")
    res = subprocess.run([str(exe), str(int(steps)), str(int(seed))], capture_output=True,
                         text=True)
    counts = {"returncode": res.returncode}
    for item in res.stdout.split():
        key, _, value = item.partition("=")
        if value:
            counts[key] = int(value)
    return counts, res.stderr


def main(argv=None):
    """``python -m quadsym_codegen.fuzz``: export, build, fuzz, print the counts.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 when every check held, 1 if not, 2 when the program cannot be built.
    """
    ap = argparse.ArgumentParser(prog="python -m quadsym_codegen.fuzz", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1_000_000, help="controller steps (default 1000000)")
    ap.add_argument("--seed", type=int, default=SEED, help="seed of the hostile writes (default %(default)s)")
    ap.add_argument("--precision", choices=("double", "float"), default="double",
                    help="the export's arithmetic (default double)")
    ap.add_argument("--export", metavar="DIR", help="an existing export (default: a fresh "
                                                    "export of the paper's controller)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="quadsym_fuzz_") as tmp:
        export = (load_export(args.export) if args.export
                  else export_c(Path(tmp) / "export", precision=args.precision, vectors=False))
        try:
            exe = build_fuzzer(export, Path(tmp) / "build")
        except BuildError as exc:
            print(f"fuzz: cannot build under the sanitizers: {exc}", file=sys.stderr)
            return 2
        counts, err = run_fuzzer(exe, args.steps, args.seed)
    sys.stderr.write(err)
    print(" ".join(f"{k}={v}" for k, v in counts.items()))
    return 0 if counts["returncode"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
