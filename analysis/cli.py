"""Subcommands contributed by analysis (entry-point group ``quadsym.commands``).

``quadsym lyapunov`` and ``quadsym linearize``; each ``register_*(subparsers)`` adds its
parser and sets ``func``.  Bad values raise ValueError/ParameterError in the handler,
which ``quadsym.cli.main`` turns into a one-line error and exit code 2.
"""

from quadsym.cli import integer_at_least, positive_float


_nonneg_int = integer_at_least(0)


def _add_gain_flags(p):
    p.add_argument("--controller", choices=("ft", "pd"), default="ft",
                   help="finite-time (16)+(32) or the PD baseline of Remark 3 (exponents 1)")
    p.add_argument("--K-p", type=float, nargs=3, metavar=("KX", "KY", "KZ"), default=None,
                   help="position gains K_p of (16), m/s^2 (default 4.2 4.5 4.5)")
    p.add_argument("--K-d", type=float, nargs=3, metavar=("KX", "KY", "KZ"), default=None,
                   help="velocity gains K_d of (16), m/s^2 (default 3.8 3.8 3.8)")
    p.add_argument("--alpha-1", type=float, default=None, help="alpha_1 of (16) (default 3/4); "
                   "alpha_2 = 2 alpha_1/(1 + alpha_1)")
    p.add_argument("--beta-1", type=float, default=None, help="beta_1 of (32) (default 6)")
    p.add_argument("--beta-2", type=float, default=None, help="beta_2 of (32) (default 5)")
    p.add_argument("--r", type=float, default=None, help="r of (32) in (-1/2, 0) (default -2/7)")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="controller rate, Hz")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the random samples")
    p.add_argument("--out-dir", required=True, help="directory for the report, JSON and PNGs")


def gains_from_args(args):
    """A validated :class:`quadsym.params.Gains` from the flags (paper's defaults)."""
    from quadsym.params import Gains
    if getattr(args, "controller", "ft") == "pd" and (args.alpha_1 is not None or args.r is not None):
        raise ValueError("--alpha-1 and --r are exponents of the finite-time controller; "
                         "--controller pd fixes alpha_1 = alpha_2 = 1, r = 0 (Remark 3)")
    kw = {}
    if args.K_p is not None:
        kw["K_p"] = tuple(args.K_p)
    if args.K_d is not None:
        kw["K_d"] = tuple(args.K_d)
    if args.alpha_1 is not None:
        kw["alpha_1"] = args.alpha_1
        kw["alpha_2"] = 2 * args.alpha_1 / (1 + args.alpha_1)
    for name in ("beta_1", "beta_2", "r"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    return Gains(**kw)


def _lyapunov(args):
    from quadsym.params import Params
    from .lyapunov_report import run_lyapunov
    g = gains_from_args(args)
    Params(gains=g)  # Remark 2 check: K_pz + K_dz < g
    res = run_lyapunov(args.out_dir, controller=args.controller, gains=g, samples=args.samples,
                       seed=args.seed, omega_box=args.omega_box, local_eps=args.local_eps,
                       starts=args.starts, duration=args.duration, rate_hz=args.rate,
                       lemma2_duration=args.lemma2_duration, plots=not args.no_plots)
    for c in res["checks"]:
        w = c["worst"]["value"] if c["worst"] else float("nan")
        print(f"{c['name']:>16}: {c['points']:>8} points, holds {c['holds_fraction']:.4f}, "
              f"worst {w:+.4g} ({c['worst']['source'] if c['worst'] else '-'})")
    for e in res["lemma2"]:
        print(f"lemma 2 [{e['label']}]: bound {e['bound_paper_s']:.3g} s, settled "
              f"{e['settling_time_s']} s")
    print(f"wrote {args.out_dir}/lyapunov.md, lyapunov.json")
    return 0


def register_lyapunov(sub):
    p = sub.add_parser("lyapunov", help="numerical checks of the Lyapunov arguments (18)-(23), (34)-(52) and Lemma 2")
    _add_gain_flags(p)
    p.add_argument("--samples", type=_nonneg_int, default=200_000,
                   help="sampled states per domain (default 200000)")
    p.add_argument("--omega-box", type=positive_float, default=5.0,
                   help="half-width of the sampled Omega_e box, rad/s")
    p.add_argument("--local-eps", type=positive_float, default=1e-3,
                   help="|e_v| radius of the near-equilibrium samples")
    p.add_argument("--starts", type=_nonneg_int, default=20, help="IPOPT starts per inequality")
    p.add_argument("--duration", type=positive_float, default=20.0,
                   help="seconds of the simulated run whose states are checked")
    p.add_argument("--lemma2-duration", type=positive_float, default=10.0,
                   help="seconds of each Lemma 2 simulation")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=_lyapunov)


def _linearize(args):
    from quadsym.params import Params
    from .linearize_report import run_linearize
    g = gains_from_args(args)
    Params(gains=g)
    res = run_linearize(args.out_dir, controller=args.controller, gains=g, rate_hz=args.rate,
                        step=args.step, duration=args.duration, samples=args.samples,
                        seed=args.seed, plots=not args.no_plots)
    print(f"hover linearization: {len(res['state_names'])} states, {len(res['input_names'])} "
          f"inputs, controllable = {res['controllable']} (rank {res['controllability_rank']})")
    if "closed_loop_eigenvalues" in res:
        eig = ", ".join(f"{a:+.4g}{b:+.4g}j" for a, b in res["closed_loop_eigenvalues"])
        print(f"PD closed-loop eigenvalues: {eig}")
    else:
        print(res["finite_time"]["equilibrium_jacobian"])
    print(f"wrote {args.out_dir}/linearize.md, linearize.json")
    return 0


def register_linearize(sub):
    p = sub.add_parser("linearize", help="hover linearization, PD poles and margins, FT Jacobian growth")
    _add_gain_flags(p)
    p.add_argument("--samples", type=_nonneg_int, default=200,
                   help="operating points along the trajectory for the FT linearization")
    p.add_argument("--step", type=positive_float, default=0.2,
                   help="size of the position step for the linear-vs-nonlinear comparison, m")
    p.add_argument("--duration", type=positive_float, default=10.0,
                   help="seconds of the simulated runs")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=_linearize)
