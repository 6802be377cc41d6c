"""``quadsym simulate`` and ``quadsym reproduce``: the commands that fly section 4.

Registered like every other command, through the entry-point group ``quadsym.commands``
(pyproject.toml); their flags come from :mod:`quadsym.flags` and :mod:`quadsym.params_flags`,
and the simulator loads only when a command runs, so ``--help`` needs neither numpy nor
CasADi.
"""
from .defaults import RELATIVE_BAND
from .flags import (add_common_flags, add_deprecated_alias, add_disturbance_flag, add_duration_flag,
                    add_rate_flag, command_parser, param_default, param_help, positive_float)
from .params_flags import TypedValue, add_params_flags, announce, resolve


def _simulate(args):
    from .outputs import atomic_file, check_file_destination
    from .simulation import simulate
    check_file_destination(args.out)          # before any work: exit 2, one line
    params, record = resolve(args)
    announce(record)
    tr = simulate(controller=args.controller, integrator=args.integrator, params=params)
    with atomic_file(args.out) as tmp:        # the CSV appears whole or not at all
        tr.to_csv(tmp)
    e = tr.p[-1] - tr.ref[-1]
    print(f"wrote {args.out}: {tr.t.size} samples, final position error "
          f"({e[0]:+.2e}, {e[1]:+.2e}, {e[2]:+.2e}) m, clipped rotor-samples "
          f"{int(tr.n_clipped.sum())}")
    return 0


def _reproduce(args):
    from .reproduce import reproduce
    params, record = resolve(args)
    announce(record)
    reproduce(args.out_dir, band=args.band, animation=args.animation, readings=args.readings,
              params=params, params_record=record)
    return 0


def register_simulate(sub):
    """Add ``quadsym simulate`` to the ``quadsym`` subparsers (entry point).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``quadsym`` subparsers.
    """
    from .params import ATTITUDE_LAWS, ControllerConfig
    from .structure import INTEGRATORS
    p = command_parser(sub, "simulate")
    add_common_flags(p)
    add_disturbance_flag(p)
    add_duration_flag(p)
    p.add_argument("--integrator", choices=INTEGRATORS, default=INTEGRATORS[0],
                   help="plant integrator over each controller period (default %(default)s)")
    p.add_argument("--attitude-law", choices=ATTITUDE_LAWS, action=TypedValue,
                   default=param_default(ControllerConfig, "attitude_law"),
                   help=param_help(ControllerConfig, "attitude_law"))
    p.add_argument("--out", required=True, help="CSV file to write (required)")
    add_params_flags(p)
    p.set_defaults(func=_simulate)


def register_reproduce(sub):
    """Add ``quadsym reproduce`` to the ``quadsym`` subparsers (entry point).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``quadsym`` subparsers.
    """
    p = command_parser(sub, "reproduce")
    p.add_argument("--out-dir", required=True, help="directory for tables, figures and JSON "
                                                     "(required)")
    p.add_argument("--relative-band", dest="band", type=positive_float, default=RELATIVE_BAND,
                   help="relative band of the secondary settling table, a fraction of each "
                        "step (default %(default)s; the headline Table 1 uses 1 mm, "
                        "quadsym.band_study.HEADLINE)")
    add_deprecated_alias(p, "--band", "--relative-band", "band", type=positive_float)
    add_duration_flag(p, "simulated time of each run")
    add_rate_flag(p)
    p.add_argument("--animation", action="store_true",
                   help="also write flight.gif, FT and PD side by side in 3D (about 75 s on 2 cores; "
                        "default off)")
    p.add_argument("--readings", action="store_true",
                   help="also fly the readings the paper points to: ideal actuators, the "
                        "backward-difference start-up, every mode as an ensemble of one-ulp "
                        "perturbations (about 2 minutes; default off)")
    add_params_flags(p)
    p.set_defaults(func=_reproduce)
