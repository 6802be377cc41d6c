"""Subcommands contributed by analysis (entry-point group ``quadsym.commands``).

``quadsym lyapunov``, ``quadsym linearize`` and ``quadsym precision``; each ``register_*(subparsers)`` adds its
parser and sets ``func``.  Bad values raise ParameterError or UsageError in the handler,
which ``quadsym.cli.main`` turns into a one-line error and exit code 2.
"""

from quadsym.defaults import SEED
from quadsym.errors import UsageError
from quadsym.flags import (add_controller_flag, add_deprecated_alias, add_omega_d_flag, add_rate_flag,
                           add_settings_flags, command_parser, integer_at_least, nonnegative_float,
                           param_help, positive_float, real_or_fraction, settings_from_args)
from quadsym.params import ATTITUDE_LAWS, Gains
from quadsym.params_flags import add_params_flags, announce, resolve

from .settings import LinearizeSettings, LyapunovSettings


_nonneg_int = integer_at_least(0)



def _add_gain_flags(p):
    add_controller_flag(p, "finite-time (16)+(32) or the PD baseline of Remark 3 (exponents 1)")
    p.add_argument("--K-p", type=float, nargs=3, metavar=("KX", "KY", "KZ"), default=None,
                   help=param_help(Gains, "K_p"))
    p.add_argument("--K-d", type=float, nargs=3, metavar=("KX", "KY", "KZ"), default=None,
                   help=param_help(Gains, "K_d"))
    p.add_argument("--alpha-1", type=real_or_fraction, default=None,
                   help=param_help(Gains, "alpha_1") + "; alpha_2 follows Theorem 1")
    p.add_argument("--beta-1", type=float, default=None, help=param_help(Gains, "beta_1"))
    p.add_argument("--beta-2", type=float, default=None, help=param_help(Gains, "beta_2"))
    p.add_argument("--r", type=real_or_fraction, default=None,
                   help=param_help(Gains, "r") + "; a number or a fraction, e.g. --r -2/7")
    add_rate_flag(p)
    add_params_flags(p)
    p.add_argument("--seed", type=_nonneg_int, default=SEED,
                   help="seed of the random samples (default %(default)s)")
    p.add_argument("--out-dir", required=True, help="directory for the report, JSON and PNGs "
                                                     "(required)")


def params_from_args(args):
    """The run's :class:`quadsym.Params`: ``--params``/``--preset``, then the typed flags
    and the gain flags over it (:func:`quadsym.params_flags.resolve`).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags (:func:`quadsym.params_flags.add_params_flags`, ``--K-p``, ``--K-d``,
        ``--alpha-1``, ``--beta-1``, ``--beta-2``, ``--r``, ``--controller``).

    Returns
    -------
    params : quadsym.Params
        The file's (or the paper's) values with the flags over them.
    record : dict
        Where they came from, for the output manifest.

    Raises
    ------
    quadsym.UsageError
        If ``--alpha-1`` or ``--r`` is given with ``--controller pd``.
    """
    if getattr(args, "controller", None) == "pd" and (args.alpha_1 is not None or args.r is not None):
        raise UsageError("--alpha-1 and --r are exponents of the finite-time controller; "
                         "--controller pd fixes alpha_1 = alpha_2 = 1, r = 0 (Remark 3)")
    params, record = resolve(args)
    announce(record)
    return params, record


def _lyapunov(args):
    from .lyapunov_report import run_lyapunov
    params, record = params_from_args(args)
    interval = _interval_settings(args, params.gains)
    import sys
    from .verdicts import exit_code, verdict_counts
    settings = settings_from_args(LyapunovSettings, args, rate_hz=params.config.rate_hz)
    res = run_lyapunov(args.out_dir, controller=args.controller, settings=settings,
                       plots=not args.no_plots,
                       beta_2_scan=args.beta_2_scan, check_hybrid_law=args.check_hybrid_law,
                       robustness_n=args.robustness_n, interval=interval, params=params,
                       params_record=record, verdict_budget=args.verdict_budget,
                       progress=lambda m: print(m, file=sys.stderr, flush=True),
                       scan_boxes=args.scan_boxes, region_flights=args.region_flights)
    for name, v in res["verdicts"].items():
        if v["verdict"] == "refuted":
            w = v["witness"]
            how = (f"residual >= {w['value'][0]:.6g} at "
                   + ", ".join(f"{k}={x:.6g}" for k, x in w["state"].items()))
        elif v["verdict"] == "proved":
            how = v["domain"]
        else:
            how = v.get("reason", "")
        print(f"{name:>16}: {v['verdict']:<11} {how}")
    for e in res["lemma2"]:
        print(f"lemma 2 [{e['label']}]: bound {e['bound_paper_s']:.3g} s, settled "
              f"{'never' if e['settling_time_s'] is None else format(e['settling_time_s'], '.3f')} s")
    if "beta_2_scan" in res:
        b = res["beta_2_scan"]
        print(f"beta_2 scan (beta_1 = {b['beta_1']:g}, r = {b['r']:.4g}): every attitude inequality "
              f"holds from beta_2 = {b['beta_2_min_empirical']:.3g} (bracket {b['bracket'][0]:.3g} "
              f"fails, {b['bracket'][1]:.3g} holds); the proof's (47) needs "
              f"{b['beta_2_min_proof']:.4g}")
        for camp in b.get("robustness", {}).get("campaigns", ()):
            rates = ", ".join(f"{r['controllers']['ft']['success_rate']:.3f} (beta_2 = {r['beta_2']:.4g})"
                              for r in camp["runs"])
            print(f"robustness [{camp['name']}]: FT success {rates}")
    if "attitude_law_hybrid" in res:
        print("hybrid attitude law: checks in lyapunov.json (attitude_law_hybrid)")
    if "interval_check" in res:
        print(_interval_line(res["interval_check"]))
    for line in _rigorous_extras_lines(res):
        print(line)
    print(f"wrote {args.out_dir}/lyapunov.md, lyapunov.json")
    counts = verdict_counts(res["verdicts"])
    code = exit_code(res["verdicts"], args.require, args.ignore)
    print("verdicts: " + ", ".join(f"{n} {k}" for k, n in counts.items())
          + f"; exit code {code} (--require {args.require}"
          + (f", ignoring {', '.join(args.ignore)})" if args.ignore else ")"))
    return code


def _rigorous_extras_lines(res):
    """The terminal lines of the beta_2 bracket and the region of attraction."""
    from .verdicts import verdict_counts
    t = res.get("beta_2_threshold")
    if not t:
        return []
    out = []
    from .beta2_proof import CHECKS
    for c in CHECKS:
        rec = t[c]
        top = "not proved up to the tries" if rec["proved_from"] is None else f"proved from {rec['proved_from']:.4g}"
        out.append(f"beta_2 bracket [{c}]: refuted below {rec['refuted_below']:.4g} ({rec['refuted_by']}), {top}")
    b = t["smallest_passing"]
    if b is not None:
        v = t["verdicts"]
        out.append(f"smallest passing beta_2 found: {b:.4g}; its verdicts: "
                   + ", ".join(f"{n} {k}" for k, n in verdict_counts(v).items()))
    for key, label in (("own", "these gains"), ("scan", f"beta_2 = {b:.4g}" if b else "")):
        r = res.get("region_of_attraction", {}).get(key)
        if r is None:
            continue
        out.append(f"region of attraction [{label}]: "
                   + (r["statement"] if r.get("certified") else f"not certified ({r['reason']})"))
        fl = r.get("flights")
        if fl:
            o = fl["outside"]
            out.append(f"region flights: {len(fl['inside'])} corner starts, all converged: "
                       f"{fl['all_converged']}, none clipped: {fl['none_clipped']}"
                       + (f"; outside (rates x{o['rate_factor']}): {o['clipped_steps']} clipped steps, "
                          f"converged: {o['converged']}" if o else ""))
            lag = fl.get("with_motor_lag")
            if lag:
                out.append(f"region flights with the vehicle's {lag['motor_tau_s']:g} s motor lag (not "
                           f"certified): {lag['converged']} of {lag['flights']} converged, worst final "
                           f"error {lag['worst_final_error_deg']:.3g} deg")
    return out


def _interval_settings(args, g):
    """The settings of the interval check (None without --interval) for the run's gains
    ``g``; rejects PD gains by name."""
    if not args.interval:
        return None
    import sys
    from importlib.util import find_spec
    if find_spec("flint") is None:
        raise UsageError("--interval needs python-flint (arb balls), a dependency of quadsym: pip install python-flint")
    if not -0.5 < g.r < 0:
        raise UsageError(f"--interval: r = {g.r!r} must be in (-1/2, 0): the interval check is of "
                         "the finite-time proof (Theorem 2), for the run's finite-time gains")
    return dict(check=args.interval_check, budget_s=args.interval_budget,
                progress=lambda m: print(m, file=sys.stderr, flush=True))


def _interval_line(b):
    head = (f"interval check ({b['check']}, beta_1 = {b['beta_1']:g}, beta_2 = {b['beta_2']:g}, "
            f"r = {b['r']:.4g}): ")
    if b["proved"]:
        return head + (f"PROVED on the whole state space ({b['boxes_proved']} boxes proved of "
                       f"{b['boxes_evaluated']} evaluated, depth {b['max_depth']}, {b['seconds']:.0f} s)")
    tail = (f"; counterexample at {b['counterexample']['state']}" if b["counterexample"] else "")
    return head + (f"not proved: coverage {b['coverage']:.6f} of the sphere, {b['boxes_undecided']} "
                   f"boxes undecided after {b['seconds']:.0f} s" + tail)


def register_lyapunov(sub):
    """Add the ``quadsym lyapunov`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``quadsym`` command line.
    """
    p = command_parser(sub, "lyapunov")
    _add_gain_flags(p)
    add_settings_flags(p, LyapunovSettings)
    from .beta2_scan import ROBUSTNESS_N        # light: the scan's maths load when it runs
    p.add_argument("--beta-2-scan", action="store_true",
                   help="also bisect the smallest beta_2 at which every attitude inequality holds "
                        "(adds beta_2_scan to lyapunov.json; default off)")
    p.add_argument("--robustness-n", type=_nonneg_int, default=ROBUSTNESS_N,
                   help="draws per robustness campaign of --beta-2-scan (motor lag, faults; FT and "
                        "PD for each compared beta_2); 0: none (default %(default)s)")
    p.add_argument("--check-hybrid-law", action="store_true",
                   help="also check the sign-invariant attitude law of docs/attitude_law.md (adds "
                        "attitude_law_hybrid; default off)")
    add_deprecated_alias(p, "--attitude-law", "--check-hybrid-law", "check_hybrid_law",
                         choices=ATTITUDE_LAWS, convert=lambda law: True if law == "hybrid" else None,
                         advice=lambda law: ("use --check-hybrid-law" if law == "hybrid" else
                                             "drop it (the paper's law is always checked)"))
    p.add_argument("--interval", action="store_true",
                   help="also prove the attitude inequality --interval-check for these gains on the "
                        "whole state space by interval branch and bound (adds interval_check to "
                        "lyapunov.json; default off)")
    from .verdicts import INTERVAL_CHECKS       # light: the maths load when the check runs
    p.add_argument("--interval-check", choices=INTERVAL_CHECKS, default="dV2",
                   help="what --interval proves: dV2/dt < 0, (48), or (52) where e0 >= 0 "
                        "(default %(default)s)")
    p.add_argument("--interval-budget", type=positive_float, default=120.0,
                   help="wall-clock budget of --interval, seconds (default %(default)s)")
    from .verdicts import INTERVAL_BUDGET_S, REQUIREMENTS, VERDICT_NAMES
    p.add_argument("--verdict-budget", type=nonnegative_float, default=INTERVAL_BUDGET_S,
                   help="wall-clock budget of each rigorous interval check behind the verdicts "
                        "(dV2/dt, (48)), seconds; 0: none (default %(default)s)")
    from .beta2_proof import SCAN_BOXES
    p.add_argument("--scan-boxes", type=_nonneg_int, default=SCAN_BOXES,
                   help="budget of the rigorous beta_2 scan (the smallest beta_2 the interval "
                        "check proves, its verdicts and the region of attraction the rotors "
                        "hold), run beside the sampled checks, in boxes per inequality (the same "
                        "answer on any machine); 0: none (default %(default)s)")
    p.add_argument("--region-flights", action="store_true",
                   help="also fly the whole aircraft from the certified region's box corners and "
                        "from a start outside it (default off)")
    p.add_argument("--require", choices=REQUIREMENTS, default=REQUIREMENTS[0],
                   help="exit code 1 when an inequality is refuted ('not-refuted'), or also when "
                        "one is only 'not refuted' or 'undecided' ('proved'); default %(default)s")
    p.add_argument("--ignore", nargs="+", default=(), metavar="INEQUALITY", choices=VERDICT_NAMES,
                   help="inequalities left out of the exit code (still reported), e.g. eq51, "
                        "which fails at e0 = -1 whatever the gains (docs/analysis.md); default: none")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (default: plots on)")
    p.set_defaults(func=_lyapunov)


def _linearize(args):
    from .linearize_report import run_linearize
    params, record = params_from_args(args)
    res = run_linearize(args.out_dir, controller=args.controller,
                        settings=settings_from_args(LinearizeSettings, args), seed=args.seed,
                        plots=not args.no_plots, params=params, params_record=record)
    print(f"hover linearization: {len(res['state_names'])} states, {len(res['input_names'])} "
          f"inputs, controllable = {res['controllable']} (rank {res['controllability_rank']})")
    if params.vehicle.motor_tau > 0:
        print(f"motor lag {params.vehicle.motor_tau:g} s: the closed loops below add the 4 motor "
              "speeds as states")
    if "closed_loop_eigenvalues" in res:
        eig = ", ".join(f"{a:+.4g}{b:+.4g}j" for a, b in res["closed_loop_eigenvalues"])
        print(f"PD closed-loop eigenvalues: {eig}")
    else:
        print(res["finite_time"]["equilibrium_jacobian"])
    d = res["discrete"]
    from .linearize_report import boundary_line
    print(f"PD loop as flown ({d['omega_d_mode']}, {d['rate_hz']:g} Hz): spectral radius "
          f"{d['spectral_radius']:.6f} ({'stable' if d['stable'] else 'unstable'}); "
          + (lambda t: t[0].lower() + t[1:])(boundary_line(d["stability_boundary"],
                                                           d["rate_scan"][-1]["rate_hz"])))
    print(f"wrote {args.out_dir}/linearize.md, linearize.json")
    return 0


def register_linearize(sub):
    """Add the ``quadsym linearize`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``quadsym`` command line.
    """
    p = command_parser(sub, "linearize")
    _add_gain_flags(p)
    add_settings_flags(p, LinearizeSettings)
    add_omega_d_flag(p)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (default: plots on)")
    p.set_defaults(func=_linearize)


def _precision(args):
    import sys
    from .precision import FACTORS
    from .precision_report import run_precision
    factors = tuple(args.factors.split(",")) if args.factors else tuple(FACTORS)
    for f in factors:
        if f not in FACTORS:
            raise UsageError(f"--factors: {f!r} must be one of {', '.join(FACTORS)}")
    params, _ = resolve(args)
    res = run_precision(args.out_dir, params, factors=factors, plots=not args.no_plots,
                        progress=lambda m: print(m, file=sys.stderr, flush=True))
    for e in res["factors"]:
        if e["kind"] == "categorical" or e["disturbance"] != "none":
            continue
        fx = e["fit"]["ft"]["pos_x"]["exponent"]
        pe = (e["predicted_exponent"].get("ft") or {}).get("pos_x")
        print(f"FT x residual ~ {e['factor']}^p: measured p = "
              f"{'n/a' if fx is None else f'{fx:.2f}'}, homogeneity predicts {pe:.2f}")
    print(f"wrote {args.out_dir}/precision.md, precision.json")
    return 0


def register_precision(sub):
    """Add the ``quadsym precision`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``quadsym`` command line.
    """
    p = command_parser(sub, "precision")
    p.add_argument("--out-dir", required=True, help="directory for precision.json, .md and PNGs "
                                                     "(required)")
    p.add_argument("--factors", default=None,
                   help="comma-separated factors (default: all: rate_hz, filter_wn, omega_d, "
                        "motor_lag, delay, noise_pos)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (default: plots on)")
    add_params_flags(p)
    p.set_defaults(func=_precision)
