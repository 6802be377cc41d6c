"""``quadsym campaign``: a Monte Carlo robustness campaign, FT vs PD (paired), from the shell.

Registered through the entry-point group ``quadsym.commands`` (pyproject.toml), as the
commands of codegen and analysis are.  Bad input, a campaign that does not fit in memory,
a campaign without any ``--knob`` and an unreachable scheduler exit with code 2 and one
line before any work.  Ctrl-C (SIGINT to the process group or to this process alone), SIGTERM or SIGHUP
stops the workers (local pool terminated, Dask futures cancelled) and exits with code
128 + the signal's number (130, 143, 129) and one line saying what was kept: the output
set appears only when every run is done, but every batch that came back is kept in a
journal beside it (quadsym.campaign.journal), and the same command with ``--resume``
continues from there.
"""
import sys

from ..flags import add_settings_flags, command_parser, integer_at_least, param_help, positive_float
from ..params_flags import TypedValue, add_params_flags, announce, resolve
from ..defaults import WORKER_TIMEOUT_S
from ..params import ATTITUDE_LAWS, OMEGA_D_MODES, ControllerConfig, Gains, ParameterError
from .progress import EVERY
from .spec import KNOBS, OPEN_BOUND_KNOBS, CampaignError, CampaignSpec, Criteria, parse_knobs

#: Arguments that do not change a campaign's results (left out of the journal's fingerprint,
#: so --resume may change them).
NOT_RESULTS = ("func", "command", "workers", "scheduler", "worker_timeout", "quiet", "no_plots",
               "progress_every", "resume", "out_dir")

#: The gains of :class:`quadsym.Gains` a flag sets (``--beta-1``, ``--beta-2``); the others
#: stay the paper's.
GAIN_FLAGS = ("beta_1", "beta_2")


def register(sub):
    """Add ``quadsym campaign`` to the ``quadsym`` subparsers (entry point ``quadsym.commands``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``quadsym`` command line (``add_subparsers()``).
    """
    _pos_int = integer_at_least(1)
    p = command_parser(sub, "campaign")
    p.epilog = _knob_table()
    add_settings_flags(p, CampaignSpec)          # -n, --seed, --duration, --disturbance, --batch, --kernel, --flip
    p.add_argument("--rate", type=positive_float, default=CampaignSpec.rate_hz, action=TypedValue, help="controller rate, Hz (default %(default)g)")
    p.add_argument("--knob", action="append", default=None, metavar="NAME=VALUE",
                   help="spread or fault maximum s, repeatable or comma-separated; at least one > 0 "
                        "is required (default: none given); names (unit of s): "
                        + ", ".join(f"{k} ({unit})" for k, (unit, _, _) in KNOBS.items())
                        + "; their meaning is listed below")
    p.add_argument("--omega-d", choices=OMEGA_D_MODES, default=ControllerConfig.omega_d, action=TypedValue,
                   help="how the controller obtains Omega_d (default %(default)s)")
    p.add_argument("--attitude-law", choices=ATTITUDE_LAWS, default=CampaignSpec.attitude_law,
                   action=TypedValue,
                   help="quaternion error fed to (32): 'paper' = (29) as printed, 'hybrid' = "
                        "sign-invariant (docs/attitude_law.md); default %(default)s")
    for name in GAIN_FLAGS:
        p.add_argument("--" + name.replace("_", "-"), type=float, default=None,
                       help=param_help(Gains, name) + "; flown by FT, and by PD (Remark 3)")
    p.add_argument("--controllers", default=",".join(CampaignSpec.controllers),
                   help="comma-separated subset of ft,pd (default %(default)s)")
    add_settings_flags(p, Criteria)              # --band, --hold
    p.add_argument("--workers", type=_pos_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786 (default: none, local workers)")
    p.add_argument("--worker-timeout", type=positive_float, default=WORKER_TIMEOUT_S, metavar="S",
                   help="with --scheduler: seconds to wait while the scheduler has no worker "
                        "before ending with exit code 1 (default %(default)g)")
    p.add_argument("--out-dir", required=True, help="folder of the outputs (required)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted campaign of the same arguments from the batches "
                        "its journal kept beside --out-dir (default off: start afresh)")
    p.add_argument("--no-plots", action="store_true", help="no PNG figures (default: plots on)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (default off)")
    p.add_argument("--progress-every", type=positive_float, default=EVERY, metavar="S",
                   help="seconds between progress lines when stderr is not a terminal "
                        "(besides one per tenth of the work; default %(default)g)")
    add_params_flags(p)
    p.set_defaults(func=_main)


def _knob_table():
    """The epilog of ``campaign --help``: each knob, the unit of its value s and what it
    draws (u uniform in [-1, 1], v uniform in [0, 1], one per draw)."""
    lines = ["knobs (--knob NAME=s; u ~ U(-1, 1), v ~ U(0, 1), drawn per run):"]
    for k, (unit, top, meaning) in KNOBS.items():
        bound = ("" if top == float("inf") else
                 f", s < {top:g}" if k in OPEN_BOUND_KNOBS else f", s <= {top:g}")
        lines.append(f"  {k:<10} ({unit}{bound}): {meaning}")
    return "\n".join(lines)


def _spec(args):
    if args.scheduler and args.workers:
        raise CampaignError("give --workers (local) or --scheduler (Dask), not both")
    knobs = parse_knobs(args.knob)
    if not any(v > 0 for v in knobs.values()):
        raise CampaignError("no --knob > 0 given: every draw would be the paper's scenario, N identical "
                            "runs with confidence intervals of zero width; give at least one --knob "
                            "NAME=VALUE, e.g. --knob mass=0.1,attitude=30 (one flight: quadsym simulate)")
    crit = Criteria(band=args.band, hold=args.hold)
    # the file's (or the paper's) vehicle, gains and controller configuration, with the
    # typed --rate/--omega-d/--attitude-law and the gain flags over them; the campaign's
    # own duration, disturbance and knobs stay its flags
    try:
        params, record = resolve(args)
    except ParameterError as exc:
        raise CampaignError(str(exc)) from None
    announce(record)
    cfg = params.config
    spec = CampaignSpec(n=args.n, seed=args.seed, duration=args.duration, rate_hz=cfg.rate_hz,
                        vehicle=params.vehicle,
                        knobs=knobs, disturbance=args.disturbance, omega_d=cfg.omega_d,
                        controllers=tuple(c.strip() for c in args.controllers.split(",") if c.strip()),
                        criteria=crit, batch=args.batch, kernel=args.kernel,
                        attitude_law=cfg.attitude_law, flip=args.flip, gains=params.gains)
    return spec, record


def _main(args):
    from ..interrupts import on_interrupt
    from ..outputs import DiskFullError, OutputSet, check_free_space, is_disk_full
    from .memory import check_fits, disk_bytes
    from .pool import default_workers, start_early
    spec, record = _spec(args)
    flown = {name: getattr(spec.gains, name) for name in GAIN_FLAGS}   # the gains that fly, not None
    flown.update(rate=spec.rate_hz, omega_d=spec.omega_d, attitude_law=spec.attitude_law,
                 params_record=record)                  # as flown, a parameter file's included
    outset = OutputSet(args.out_dir, "campaign", {**vars(args), **flown}, seed=args.seed)   # checked now
    workers = 1 if args.scheduler else (args.workers or default_workers())
    check_fits(spec, workers)
    check_free_space(outset.dest, disk_bytes(spec), "the campaign outputs")
    # the workers' fork server imports numpy, CasADi and the loop while this process does
    start_early(workers, -(-spec.n // spec.batch))
    from . import journal as campaign_journal
    from . import kernel as campaign_kernel
    from .backends import ClusterError, DaskBackend, LocalBackend
    from .progress import Progress
    from .report import write_outputs
    from .batches import prebuild
    from .runner import run_campaign
    from ..cli import invocation
    settings = {k: v for k, v in {**vars(args), **flown}.items()
                if k not in NOT_RESULTS and not callable(v)}
    settings["kernel"] = campaign_kernel.resolve_kernel(spec.kernel)   # what flies, not "auto"
    journal, note = campaign_journal.Journal.open(outset.dest, settings, args.resume)
    if note:
        print(f"quadsym campaign: {note}", file=sys.stderr)
    if journal is not None:
        campaign_journal.ACTIVE.update(journal=journal, n=spec.n, command=invocation("--resume"))
    backend = bar = None
    stage = "flying"

    def ended():
        """After Ctrl-C, SIGTERM or SIGHUP: stop the workers, keep what came back for
        --resume, and say so in the one line quadsym.cli.main prints."""
        nonlocal journal
        from ..interrupts import what_happened
        if bar is not None:
            bar.close()
        _close(backend)
        done = 0 if bar is None else bar.done
        kept = f"nothing was written to {args.out_dir} (an earlier set there is kept as it was)"
        resume = ""
        if journal is not None:
            resume = journal.kept_hint(spec.n, invocation("--resume"),
                                       flights_per_draw=len(spec.controllers))
            if not resume:
                journal.discard()           # nothing came back: nothing to resume
            journal = None
        return (f"quadsym campaign: {what_happened()} {stage if stage == 'writing' else 'after'}"
                f"{'' if stage == 'writing' else f' {done}/{spec.n * len(spec.controllers)} flights'}; "
                f"{kept} (workers stopped){resume}")

    try:
        with on_interrupt(ended):       # the one ending path (quadsym.cli.main) prints its line
            if args.scheduler:
                _quiet_dask_client()        # the one line below says it; not dask's own ERROR lines
                backend = DaskBackend(args.scheduler, worker_timeout=args.worker_timeout)
            else:
                backend = LocalBackend(args.workers)
            try:
                prebuild(spec)  # a loop that does not compile is reported before any run
            except Exception as exc:
                raise CampaignError(f"building the campaign loop failed: {str(exc).splitlines()[0]}") from None
            bar = Progress(spec.n * len(spec.controllers), enabled=not args.quiet,
                           every=args.progress_every)
            res = run_campaign(spec, backend, progress=bar, journal=journal)
            stage = "writing"
            with outset as out:                 # the set appears whole, or not at all
                files, s = write_outputs(out.path, res, plots=not args.no_plots)
            if journal is not None:
                journal.discard()               # the set is in place: nothing left to resume
                journal = None
    except ClusterError as exc:
        _close(backend)
        done = 0 if bar is None else bar.done
        if bar is not None:
            bar.close()
        resume = "" if journal is None else journal.kept_hint(spec.n, invocation("--resume"))
        print(f"quadsym campaign: {exc}, after {done}/{spec.n * len(spec.controllers)} flights; "
              f"nothing was written to {args.out_dir}{resume}", file=sys.stderr)
        return 1
    except (OSError, DiskFullError) as exc:
        if not (isinstance(exc, DiskFullError) or is_disk_full(exc)):
            raise
        _close(backend)
        done = 0 if bar is None else bar.done
        where = exc if isinstance(exc, DiskFullError) else \
            f"no space left on the device of {journal.folder if journal else args.out_dir}"
        resume = "" if journal is None else journal.kept_hint(
            spec.n, invocation("--resume"), then=": free some space and resume with: ")
        raise DiskFullError(f"{where} (after {done}/{spec.n * len(spec.controllers)} flights)"
                            f"{resume}") from None
    finally:
        _close(backend)
        if journal is not None:
            journal.close()                 # an error: what came back stays resumable
        campaign_journal.ACTIVE.clear()
    parts = [f"{c.upper()} {r['success_rate']:.3f} [{r['success_ci95'][0]:.3f}, {r['success_ci95'][1]:.3f}]"
             for c, r in s["controllers"].items()]
    print(f"wrote {', '.join(files)} to {args.out_dir}: {spec.n} draws x {len(spec.controllers)} "
          f"controllers in {res.wall:.1f} s ({res.backend}); success {'; '.join(parts)}")
    return 0


def _quiet_dask_client():
    """Silence distributed's loggers in this process (its ERROR tracebacks and INFO lines
    when the scheduler goes):
    the campaign's own line says what happened.  distributed configures its loggers when it
    is imported, so it is imported first."""
    import logging
    try:
        import distributed  # noqa: F401
    except ImportError:
        return              # DaskBackend says what to install
    # every logger of distributed's (it sets levels per logger in its config): the client's
    # ERROR tracebacks and the comms' INFO lines when the scheduler goes
    names = ["distributed", "distributed.client", "distributed.batched", "distributed.core",
             "distributed.comm"] + [n for n in logging.root.manager.loggerDict
                                    if n.startswith("distributed")]
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _close(backend):
    from .backends import DaskBackend
    if isinstance(backend, DaskBackend):
        backend.close()
