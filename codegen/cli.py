"""Subcommands contributed by codegen (entry-point group ``quadsym.commands``).

``quadsym export-c --out-dir DIR [--controller ft|pd] [--precision double|float]
[--omega-d MODE] [--prefix NAME]`` writes the C export (:func:`codegen.export.export_c`).

``quadsym sil [--controller ft|pd] [--precision double|float] [--omega-d MODE]
[--disturbance none|torque|accel] [--duration S] [--rate HZ] [--out CSV]
[--tolerance M] [--same-loop]`` flies the compiled C controller against the CasADi plant and compares
with the all-Python closed loop; exit code 0 if the largest position difference is
within the tolerance and no step was rejected, 1 otherwise.
"""
import argparse

from quadsym.cli import (add_controller_flag, add_disturbance_flag, add_duration_flag,
                         add_omega_d_flag, add_rate_flag, positive_float as _positive)

from .export import PRECISIONS, ExportOptions


def _prefix(text):
    from .export import ExportError
    try:
        ExportOptions(prefix=text)
    except ExportError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _export_c(args):
    from .export import export_c
    exp = export_c(args.out_dir, controller=args.controller, precision=args.precision,
                   omega_d=args.omega_d, prefix=args.prefix)
    names = sorted(exp.manifest["files"]) + ["test_vectors.txt", "manifest.json"]
    print(f"wrote {len(names)} files to {exp.out_dir}: {', '.join(names)}")
    print(f"inputs sha256 {exp.manifest['inputs_sha256']}")
    return 0


def register_export_c(sub):
    p = sub.add_parser("export-c", help="export the controller step as embedded C",
                       description="Export one controller step as C99 (CasADi-generated "
                                   "mathematics plus a struct/init/reset/step API).")
    p.add_argument("--out-dir", required=True, help="directory to write (required)")
    add_controller_flag(p)
    p.add_argument("--precision", choices=PRECISIONS, default=ExportOptions.precision,
                   help="arithmetic type quadsym_real (default %(default)s)")
    add_omega_d_flag(p)
    p.add_argument("--prefix", type=_prefix, default=ExportOptions.prefix,
                   help="C identifier prefixed to all symbols and files (default %(default)s)")
    p.set_defaults(func=_export_c)


def _sil(args):
    from .sil import POSITION_TOLERANCE, sil
    res = sil(controller=args.controller, omega_d=args.omega_d, precision=args.precision,
              disturbance=args.disturbance, duration=args.duration, rate_hz=args.rate,
              same_loop=args.same_loop)
    tol = POSITION_TOLERANCE[args.precision] if args.tolerance is None else args.tolerance
    ok = res.ok(tol)
    print(f"sil {args.controller}/{args.omega_d}/{args.precision}, disturbance "
          f"{args.disturbance}: {res.t.size} samples, rejected steps {int((res.rc != 0).sum())}")
    print(f"  max |p_C - p_python| = {res.position_error:.3e} m (tolerance {tol:.1e}), "
          f"max attitude difference {res.attitude_error:.3e} rad, "
          f"max |w_C - w_python| = {res.rotor_speed_error:.3e} rad/s")
    if args.same_loop:
        print(f"  max |x_C - x_(Python controller, same plant loop)| = {res.same_loop_error:.3e}")
    e = res.x[-1, :3] - res.reference.ref[-1]
    print(f"  final position error under C control ({e[0]:+.2e}, {e[1]:+.2e}, {e[2]:+.2e}) m: "
          f"{'PASS' if ok else 'FAIL'}")
    if args.out:
        import numpy as np
        header = ",".join(["t", "x", "y", "z", "x_py", "y_py", "z_py", "w1", "w2", "w3", "w4",
                           "rc"])
        np.savetxt(args.out, np.column_stack([res.t, res.x[:, :3], res.reference.p, res.w, res.rc]),
                   delimiter=",", header=header, comments="", fmt="%.12g")
        print(f"  wrote {args.out}")
    return 0 if ok else 1


def register_sil(sub):
    p = sub.add_parser("sil", help="software in the loop with the compiled C controller",
                       description="Fly the section 4 scenario with the compiled C controller "
                                   "against the CasADi plant; compare with the Python closed loop.")
    add_controller_flag(p)
    p.add_argument("--precision", choices=PRECISIONS, default=ExportOptions.precision,
                   help="arithmetic type of the compiled controller (default %(default)s)")
    add_omega_d_flag(p)
    add_disturbance_flag(p)
    add_duration_flag(p)
    add_rate_flag(p)
    p.add_argument("--tolerance", type=_positive, default=None,
                   help="largest accepted position difference, m (default: per precision, "
                        "codegen.sil.POSITION_TOLERANCE)")
    p.add_argument("--out", default=None, help="CSV of both trajectories (default: none written)")
    p.add_argument("--same-loop", action="store_true",
                   help="also fly quadsym.Controller in the same plant loop (separates "
                        "controller differences from plant evaluation order; default off)")
    p.set_defaults(func=_sil)
