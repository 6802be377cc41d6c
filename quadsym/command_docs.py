"""What each ``quadsym`` command does, writes and costs: the description paragraph of its
``--help`` (one home, read by the CLI host and by the plugins that register commands).

Each entry says what the command does, what it writes, how long it takes with the
compiled-code cache filled on the project's 2-core machine (the first run of a new loop
structure compiles it, up to a few seconds more), and gives an example.  The times are
those of ``python3 tests/benchmarks/bench_commands.py`` and of single timed runs of each
command with its defaults.  Importing this module imports nothing else.
"""

#: command -> (what it does, what it writes, how long, example command line)
COMMANDS = {
    "simulate": (
        "Fly one closed-loop flight of the paper's section 4 scenario (or of the "
        "scenario of a parameter file) with the finite-time or the PD controller.",
        "Writes one CSV file, one row per controller sample, SI units, with a header row.",
        "About 1 s for the default 40 s flight.",
        "quadsym simulate --controller ft --disturbance none --out run.csv"),
    "reproduce": (
        "Reproduce section 4 of the paper: Table 1 under the headline convergence time "
        "(within 1 mm) beside the paper's, Figs 3-5 for each disturbance case, the Omega_d "
        "modes and the command-filter scan.",
        "Writes one output set: report.md, each table as .md and .json, summary.json and "
        "the figures as PNG.",
        "About 3 s (6 s on an empty cache); --animation adds about 75 s, --readings about "
        "2 minutes.",
        "quadsym reproduce --out-dir out/"),
    "campaign": (
        "Fly N random draws (parameter errors, initial states, faults, disturbance), each by "
        "the finite-time and the PD controller on the same draw, and compare them with "
        "paired statistics; on this machine's cores or a Dask cluster.",
        "Writes runs.csv (one row per draw and controller), summary.json, summary.md and "
        "PNG figures; every finished batch is kept in a journal, so an interrupted "
        "campaign continues with --resume.",
        "About 5 s for 1000 draws of 20 s flights on 2 cores; the progress bar gives the "
        "estimate.",
        "quadsym campaign -n 1000 --knob mass=0.1,attitude=30 --out-dir camp/"),
    "export-c": (
        "Export one controller step as embedded C99: the CasADi-generated mathematics and "
        "a struct / init / reset / step API with input checks, plausible parameter ranges, "
        "a safe output and memory recovery.",
        "Writes the four C files, test_vectors.txt, manifest.json (provenance) and "
        "outputs.json.",
        "About 1 s.",
        "quadsym export-c --preset crazyflie2 --motor-order crazyflie --out-dir c/"),
    "sil": (
        "Software in the loop: fly the scenario with the exported C controller, compiled "
        "here, against the CasADi plant, and compare with the all-Python loop.",
        "Prints the largest position difference; --out writes the C loop's trajectory as "
        "CSV.  Exit code 1 when the difference exceeds --tolerance or a step was rejected.",
        "About 4 s.",
        "quadsym sil --precision float"),
    "lyapunov": (
        "Check the Lyapunov arguments of Theorems 1 and 2 for the given gains: one verdict "
        "per inequality (proved, refuted with a certified counterexample, not refuted, "
        "undecided), with the sampled, simulated and optimiser-searched evidence per domain.",
        "Writes lyapunov.json, lyapunov.md and PNG figures.  Exit code 1 when an inequality "
        "is refuted (or, with --require proved, not proved): usable as a CI check.",
        "About 15 s (25 s on an empty cache).",
        "quadsym lyapunov --beta-2 20 --require proved --out-dir lyap/"),
    "linearize": (
        "Linearize the loop at hover: the PD poles and loop margins (gain, phase, delay "
        "margins, Ms, Mt), the disturbance response, the finite-time Jacobians, and the "
        "sampled loop as flown with its stability boundary in the rate.",
        "Writes linearize.json, linearize.md and PNG figures.",
        "About 5 s.",
        "quadsym linearize --controller pd --out-dir lin/"),
    "precision": (
        "Measure where the finite-time loop's precision is lost: its ultimate bound against "
        "the rate, the filter bandwidth, the Omega_d mode, motor lag, delay and noise, "
        "fitted and set beside homogeneity's prediction.",
        "Writes precision.json, precision.md and PNG figures.",
        "About 30 s.",
        "quadsym precision --factors rate_hz,filter_wn --out-dir prec/"),
    "params": (
        "Parameter files and presets of real vehicles: list the presets, write a complete "
        "commented file, show a vehicle's derived quantities, or check that it can fly its "
        "gains.",
        "write writes one TOML file; list, show and check print.  check exits 1 when the "
        "vehicle cannot fly the gains.",
        "Under 1 s (check flies the scenario: about 2 s).",
        "quadsym params write my.toml --preset x500"),
}

#: The top-level description of ``quadsym --help``.
OVERVIEW = """\
The quadrotor and the two hovering controllers of Zhu, Du, Cheng & Chu (finite-time and
PD), built once in CasADi: fly them, reproduce the paper's section 4, check its Lyapunov
arguments, linearize the loop, fly Monte Carlo campaigns, and export the controller as
embedded C."""

#: The top-level epilog: where a new user starts.
START = """first steps:
  quadsym reproduce --out-dir out/          the paper's section 4 (about 3 s)
  quadsym params list                       the shipped vehicles
  quadsym lyapunov --out-dir lyap/          the verdicts on the paper's gains
  quadsym COMMAND --help                    what a command does, writes and costs"""


#: Each command's line in ``quadsym --help`` (its one home: the command's parser and the
#: placeholder of a command not loaded both read it).
SUMMARIES = {
    'simulate': 'fly the section 4 scenario and write a CSV',
    'reproduce': 'reproduce section 4: Table 1, Figs 3-5',
    'campaign': 'Monte Carlo robustness campaign, FT vs PD (paired)',
    'params': 'parameter files and presets of real vehicles: list, write, show, check',
    'export-c': 'export the controller step as embedded C',
    'sil': 'software in the loop with the compiled C controller',
    'lyapunov': 'numerical checks of the Lyapunov arguments (18)-(23), (34)-(52) and Lemma 2',
    'linearize': 'hover linearization, PD poles and margins, FT Jacobian growth',
    'precision': 'where finite-time precision is lost: ultimate bound vs rate, filter bandwidth, Omega_d mode, motor lag, delay, noise',
}


def description(command):
    """The ``--help`` description of ``command``: what, writes, time, example.

    Parameters
    ----------
    command : str
        A key of :data:`COMMANDS`.

    Returns
    -------
    str
        The paragraph (for ``argparse.RawDescriptionHelpFormatter``).

    Raises
    ------
    KeyError
        If ``command`` is not one of :data:`COMMANDS`.
    """
    import textwrap
    what, writes, time, example = COMMANDS[command]
    body = textwrap.fill(f"{what} {writes} {time}", width=88)
    return f"{body}\n\nexample:\n  {example}"
