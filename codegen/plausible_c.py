"""The exported C's parameter and memory checks, rendered from :mod:`quadsym.plausible`.

Python's validation and the C step's check read the same table (``RANGES``, ``RULES``,
``MEMORY_BOUNDS``), so the two cannot drift apart; ``tests/test_codegen_recovery.py``
checks that a value just outside each range is rejected by both and that Python accepts
the ends.
"""
from quadsym import layout, plausible
from quadsym.params import FILTER_WN_H_MAX
from quadsym.theta import CONTROLLER_THETA_NAMES


def range_checks(lit):
    """The C condition (over ``p->``) that every parameter is plausible.

    Parameters
    ----------
    lit : callable
        float -> the C literal of the export's precision.

    Returns
    -------
    str
        ``cond && cond ...``, one range or rule per line.
    """
    terms = []
    for name in CONTROLLER_THETA_NAMES:
        r = plausible.RANGES[name]
        lo = f"p->{name} {'>' if r.open_lo else '>='} {lit(r.lo)}"
        hi = f"p->{name} {'<' if r.open_hi else '<='} {lit(r.hi)}"
        terms.append(f"{lo} && {hi}")
    consts = dict(zero=lit(0.0), one=lit(1.0), four=lit(4.0), wn_h_max=lit(FILTER_WN_H_MAX),
                  arm_tol=lit(plausible.ARM_NORM_TOLERANCE))
    terms += [expr.format(**consts) for expr, _ in plausible.RULES]
    return "\n      && ".join(terms)


def range_doc():
    """The header's comment lines listing every range and rule.

    Returns
    -------
    str
        C comment lines (each starting ``" *"``, joined by newlines, no final
        newline): every parameter's range of :data:`quadsym.plausible.RANGES` (SI
        units) and every rule of :data:`quadsym.plausible.RULES`.
    """
    lines = [" * Plausible ranges (SI units):"]
    items = [f"{n} {plausible.RANGES[n].text()}" for n in CONTROLLER_THETA_NAMES]
    line = " *  "
    for item in items:
        if len(line) + len(item) + 2 > 88:
            lines.append(line.rstrip(","))
            line = " *  "
        line += f" {item},"
    lines.append(line.rstrip(","))
    lines.append(" * Rules across parameters:")
    lines += [f" *   {text};" for _, text in plausible.RULES]
    return "\n".join(lines)


def memory_checks(lit):
    """The C condition (over ``mem[]`` and ``rate_max`` = bound / h) that the memory is
    within :data:`quadsym.plausible.MEMORY_BOUNDS`.

    Parameters
    ----------
    lit : callable
        float -> the C literal of the export's precision.

    Returns
    -------
    str
        ``cond && cond ...``, one memory value per line.
    """
    terms = []
    for i, name in enumerate(layout.MEM_NAMES):
        kind, bound = plausible.memory_bound(name)
        b = "rate_max" if kind == "per_h" else lit(bound)
        terms.append(f"mem[{i}] >= -{b} && mem[{i}] <= {b}")
    return "\n      && ".join(terms)


def memory_rate_bound(lit):
    """The literal B of the rate memories' bound B / h.

    Parameters
    ----------
    lit : callable
        float -> the C literal of the export's precision.

    Returns
    -------
    str
        The literal.
    """
    (bound,) = {v for k, v in plausible.MEMORY_BOUNDS.values() if k == "per_h"}
    return lit(bound)


def memory_doc():
    """One phrase: each memory group and its bound.

    Returns
    -------
    str
        ``|GROUP| <= BOUND`` per group of :data:`quadsym.plausible.MEMORY_BOUNDS`
        (followed by ``" / h"`` for a bound per step size h in s), comma-separated.
    """
    out = []
    for group, (kind, bound) in plausible.MEMORY_BOUNDS.items():
        out.append(f"|{group}| <= {bound:g}" + (" / h" if kind == "per_h" else ""))
    return ", ".join(out)
