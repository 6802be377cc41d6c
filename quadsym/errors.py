"""The error hierarchy: every error quadsym raises on purpose is a :class:`QuadsymError`.

One ``except quadsym.QuadsymError`` catches them all.  Each class keeps the built-in base it
always had, so existing ``except ValueError`` or ``except RuntimeError`` code still works:

- ``quadsym.ParameterError`` (a ``ValueError``): a bad parameter or input value;
- ``quadsym.outputs.OutputError`` (``ValueError``): a destination that cannot take a set;
- ``quadsym.campaign.CampaignError`` (``ValueError``): bad campaign input;
- ``quadsym_codegen.export.ExportError`` (``ValueError``): bad export options;
- ``quadsym.UsageError`` (defined here): a command line that cannot run;
- ``quadsym.SimulationError`` (``RuntimeError``, defined here): a flight that failed (non-finite);
- ``quadsym.toolchain.CompileError`` (``RuntimeError``): a C build that failed
  (``quadsym_codegen.build.BuildError`` for an export's build);
- ``quadsym.outputs.DiskFullError`` (``RuntimeError``): no space left while writing;
- ``quadsym.campaign.backends.ClusterError`` (``RuntimeError``): a lost Dask scheduler, or
  no worker.

The command line turns the ``ValueError`` kinds and ``UsageError`` into one line and exit
code 2 (usage), the ``RuntimeError`` kinds into one line and exit code 1 (the run failed).
An exception that is not a ``QuadsymError`` (a plain ``ValueError`` included) is a bug: the
command keeps its traceback and exits with code 1, it is never reported as a usage error.
This module imports nothing, so any module can define its error on this base.
"""


class QuadsymError(Exception):
    """The base of every error quadsym raises on purpose (module doc)."""


class UsageError(QuadsymError):
    """A command-line value that is well-formed but not acceptable (exit code 2)."""


class SimulationError(QuadsymError, RuntimeError):
    """The simulation produced non-finite numbers or the integrator failed (defined here, so
    the command line can catch it without importing the simulator; ``quadsym.simulation``
    re-exports it)."""


def exception_chain(exc):
    """``exc`` and what caused it (``__cause__``, else ``__context__``), in order.

    Parameters
    ----------
    exc : BaseException or None
        The exception.

    Yields
    ------
    BaseException
        ``exc``, its cause, the cause's cause, ...
    """
    while exc is not None:
        yield exc
        exc = exc.__cause__ or exc.__context__
