"""Subcommands contributed by codegen (entry-point group ``quadsym.commands``).

``quadsym export-c --out-dir DIR [--controller ft|pd] [--precision double|float]
[--omega-d MODE] [--attitude-law LAW] [--prefix NAME] [--motor-order ORDER]`` writes the C export (:func:`quadsym_codegen.export.export_c`).

``quadsym sil [--controller ft|pd] [--precision double|float] [--omega-d MODE]
[--disturbance none|torque|accel] [--duration S] [--rate HZ] [--out CSV]
[--tolerance M] [--same-loop]`` flies the compiled C controller against the CasADi plant and compares
with the all-Python closed loop; exit code 0 if the largest position difference is
within the tolerance and no step was rejected, 1 otherwise.
"""
import argparse

from quadsym.flags import (add_controller_flag, add_settings_flags, command_parser, add_disturbance_flag, add_duration_flag,
                           add_omega_d_flag, add_rate_flag, param_help, positive_float as _positive)
from quadsym.params_flags import TypedValue, add_params_flags, announce, resolve
from quadsym.params import ATTITUDE_LAWS, ControllerConfig

from .options import ExportError, ExportOptions


def _prefix(text):
    try:
        ExportOptions(prefix=text)
    except ExportError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _export_c(args):
    from quadsym.outputs import OutputSet
    from .export import export_c
    params, record = resolve(args)
    announce(record)
    # the export writes its own provenance manifest.json; the output set's is outputs.json
    # the arguments as resolved (attitude_law None means "the parameters'")
    arguments = {**vars(args), "params": record,
                 "attitude_law": args.attitude_law or params.config.attitude_law}
    with OutputSet(args.out_dir, "export-c", arguments, manifest="outputs.json") as out:
        exp = export_c(out.path, controller=args.controller, precision=args.precision,
                       prefix=args.prefix, attitude_law=args.attitude_law, params=params,
                       motor_order=args.motor_order)
    import os
    names = sorted(os.listdir(out.dest))      # every file of the set, outputs.json included
    print(f"wrote {len(names)} files to {out.dest}: {', '.join(names)}")
    print(f"inputs sha256 {exp.manifest['inputs_sha256']}")
    return 0


def register_export_c(sub):
    """Add ``quadsym export-c`` to the ``quadsym`` subparsers (entry point ``quadsym.commands``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``quadsym`` command line (``add_subparsers()``).
    """
    p = command_parser(sub, "export-c")
    p.add_argument("--out-dir", required=True, help="directory to write (required)")
    add_controller_flag(p)
    add_settings_flags(p, ExportOptions)         # --precision, --motor-order
    add_omega_d_flag(p)
    p.add_argument("--attitude-law", choices=ATTITUDE_LAWS, default=None,
                   help=param_help(ControllerConfig, "attitude_law"))
    p.add_argument("--prefix", type=_prefix, default=ExportOptions.prefix,
                   help="C identifier prefixed to all symbols and files (default %(default)s)")
    add_params_flags(p)
    p.set_defaults(func=_export_c)


def _sil(args):
    from .sil import POSITION_TOLERANCE, check_csv_destination, sil, write_csv
    if args.out:
        check_csv_destination(args.out)       # before any work: exit 2, one line
    params, record = resolve(args)
    announce(record)
    res = sil(controller=args.controller, precision=args.precision, same_loop=args.same_loop,
              params=params)
    tol = POSITION_TOLERANCE[args.precision] if args.tolerance is None else args.tolerance
    ok = res.ok(tol)
    print(f"sil {args.controller}/{params.config.omega_d}/{args.precision}, disturbance "
          f"{params.scenario.disturbance}: {res.t.size} samples, rejected steps {int((res.rc != 0).sum())}")
    print(f"  max |p_C - p_python| = {res.position_error:.3e} m (tolerance {tol:.1e}), "
          f"max attitude difference {res.attitude_error:.3e} rad, "
          f"max |w_C - w_python| = {res.rotor_speed_error:.3e} rad/s")
    if args.same_loop:
        print(f"  max |x_C - x_(Python controller, same plant loop)| = {res.same_loop_error:.3e}")
    e = res.x[-1, :3] - res.reference.ref[-1]
    print(f"  final position error under C control ({e[0]:+.2e}, {e[1]:+.2e}, {e[2]:+.2e}) m: "
          f"{'PASS' if ok else 'FAIL'}")
    if res.rotor_speed_error > 1e3 * max(res.position_error, 1e-300) and args.controller == "ft":
        from .sil_divergence import divergence
        d = divergence(res, args.controller, params.config.omega_d)
        import numpy as np
        j = int(np.argmax(d["channels_worst"][1:]))
        print(f"  why the rotor speeds differ more than the positions: the two loops' states "
              f"differ by {d['dq']:.1e} in q and {d['dOmega']:.1e} rad/s in Omega (last-bit "
              f"plant differences grown by the loop); at t = {d['t_worst']:.3f} s the torque "
              f"tau{j + 1} differs by {d['channels_worst'][1 + j]:.1e} N m because xi_{j + 1} of "
              f"(32) = {d['xi_c'][j]:.1e} sits where sig^r_3 has slope {d['slope'][j]:.1e}: "
              "the finite-time law amplifies tiny state differences near its equilibrium")
    if args.out:
        write_csv(res, args.out)              # appears whole or not at all
        print(f"  wrote {args.out}")
    return 0 if ok else 1


def register_sil(sub):
    """Add ``quadsym sil`` to the ``quadsym`` subparsers (entry point ``quadsym.commands``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``quadsym`` command line (``add_subparsers()``).
    """
    p = command_parser(sub, "sil")
    add_controller_flag(p)
    add_settings_flags(p, ExportOptions, skip=("motor_order",))    # --precision
    add_omega_d_flag(p)
    add_disturbance_flag(p)
    add_duration_flag(p)
    add_rate_flag(p)
    p.add_argument("--tolerance", type=_positive, default=None,
                   help="largest accepted position difference, m (default: per precision, "
                        "quadsym_codegen.sil.POSITION_TOLERANCE)")
    p.add_argument("--out", default=None, help="CSV of both trajectories (default: none written)")
    p.add_argument("--same-loop", action="store_true",
                   help="also fly quadsym.Controller in the same plant loop (separates "
                        "controller differences from plant evaluation order; default off)")
    p.add_argument("--attitude-law", choices=ATTITUDE_LAWS, default=ControllerConfig.attitude_law,
                   action=TypedValue, help=param_help(ControllerConfig, "attitude_law"))
    add_params_flags(p)
    p.set_defaults(func=_sil)
