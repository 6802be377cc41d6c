"""A one-line progress bar on stderr for long runs."""
import sys
import time

from ..validation import ParameterError

#: Seconds between progress lines in a log (not a terminal), besides one per tenth of the work.
EVERY = 10.0


class Progress:
    """Progress of ``total`` runs on stderr, shown from the start (0/total at creation).

    On a terminal the line is redrawn in place (``\\r``); otherwise a line is printed at
    every tenth of the work and at least every ``every`` seconds, so a log shows that a
    long campaign is alive.

    Parameters
    ----------
    total : int
        Number of runs the work consists of (> 0).
    label : str
        Text at the start of the line.
    stream : file-like, optional
        Where the line goes (default ``sys.stderr``).
    enabled : bool
        False: count, but print nothing.
    every : float
        Largest time between two lines when ``stream`` is not a terminal (s, > 0).
    clock : callable, optional
        Returns the time in seconds the elapsed time is read from
        (default ``time.perf_counter``; tests pass a fake clock).

    Raises
    ------
    ValueError
        ``every`` is not a number > 0.
    """

    def __init__(self, total, label="campaign", stream=None, enabled=True, every=EVERY,
                 clock=time.perf_counter):
        if not (isinstance(every, (int, float)) and not isinstance(every, bool) and every > 0):
            raise ParameterError(f"every = {every!r} must be a number of seconds > 0")
        self.total, self.label, self.done = total, label, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.every = every
        self.clock = clock
        self.t0 = clock()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_decile = -1
        self._last_print = -float("inf")
        self.update(0)

    def update(self, k):
        """Count ``k`` more runs done and redraw (or print) the line when due.

        Parameters
        ----------
        k : int
            Runs finished since the last update (0 to just redraw).
        """
        self.done += k
        if not self.enabled:
            return
        frac = self.done / self.total
        el = self.clock() - self.t0
        eta = f"{el / frac - el:5.1f} s" if frac > 0 else "    - s"
        bar = "#" * int(30 * frac)
        line = f"{self.label} [{bar:<30}] {self.done}/{self.total} runs {el:6.1f} s, eta {eta}"
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done >= self.total else ""))
            self.stream.flush()
        elif int(10 * frac) > self._last_decile or el - self._last_print >= self.every:
            self._last_decile = int(10 * frac)
            self._last_print = el
            self.stream.write(line + "\n")
            self.stream.flush()

    def close(self):
        """End an unfinished in-place line (after an interrupt) so the next message starts clean."""
        if self.enabled and self.tty and self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()
