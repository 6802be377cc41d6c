"""Temporary folders named by the process that owns them, and clearing those of ended runs.

A run builds its output set in a ``.quadsym-tmp-*`` folder beside the destination, and a
native build in a ``.build-*`` folder in the cache; both are renamed into place or removed
when the run ends, even on Ctrl-C or SIGTERM.  A run killed with ``kill -9`` (or by the
OOM killer, or a power cut) cannot remove them.  So each such folder carries its owner in
its name, ``...-p<pid>s<start>-...`` (the pid and the process's start time in clock ticks
since boot, which tells a reused pid from the original), and a later run removes the
folders whose owner has ended (:func:`clear_dead`), saying so in one line.  A folder
whose owner is alive -- a concurrent run -- is never touched, and neither is one without
an owner tag (made by another program, or an older quadsym).
"""
import os
import re
import shutil
import sys

#: The owner tag in a folder name: -p<pid>s<start time>- (then mkdtemp's random part).
_TAG = re.compile(r"-p(\d+)s(\d+)-[A-Za-z0-9_]*$")


def _start_time(pid):
    """Start time of process ``pid`` in clock ticks since boot (/proc); None if it is gone
    (or a zombie), 0 where /proc is missing."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except FileNotFoundError:
        return None
    except OSError:
        return 0
    fields = stat[stat.rfind(b")") + 2:].split()
    if fields and fields[0] == b"Z":
        return None
    return int(fields[19])          # field 22 of stat(5): starttime


def owner_tag():
    """``p<pid>s<start>`` of this process, for the names of its temporary folders.

    Returns
    -------
    str
        The tag (start 0 where /proc is missing).
    """
    pid = os.getpid()
    return f"p{pid}s{_start_time(pid) or 0}"


def owner_alive(name):
    """Whether the process named in a temporary folder's ``name`` is still running.

    Parameters
    ----------
    name : str
        The folder name (``.quadsym-tmp-out-p123s456-abcd1234``).

    Returns
    -------
    bool or None
        True or False from the tag; None when the name has no owner tag.
    """
    m = _TAG.search(name)
    if m is None:
        return None
    pid, start = int(m.group(1)), int(m.group(2))
    now = _start_time(pid)
    if now is None:
        return False
    return start == 0 or now == 0 or now == start


def clear_dead(parent, prefixes, announce=True):
    """Remove the folders in ``parent`` whose name starts with one of ``prefixes`` and whose
    owner process has ended; print one line naming them (``announce``).

    Parameters
    ----------
    parent : str or os.PathLike
        The directory to look in (beside an output, or the build cache).
    prefixes : sequence of str
        Name prefixes of the temporary folders (``".quadsym-tmp-"``, ``".build-"``).
    announce : bool
        Print ``quadsym: cleared N leftover(s) of ended runs in DIR: names`` to stderr.

    Returns
    -------
    list of str
        The names removed.
    """
    try:
        names = os.listdir(parent)
    except OSError:
        return []
    gone = []
    for name in sorted(names):
        if not name.startswith(tuple(prefixes)) or owner_alive(name) is not False:
            continue
        path = os.path.join(parent, name)
        try:
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.unlink(path)
        except FileNotFoundError:
            continue                # another run cleared it meanwhile
        except OSError:
            continue                # not ours to remove (permissions): left as it is
        gone.append(name)
    if gone and announce:
        s = "" if len(gone) == 1 else "s"
        print(f"quadsym: cleared {len(gone)} leftover{s} of ended runs in {parent}: "
              f"{', '.join(gone)}", file=sys.stderr, flush=True)
    return gone


__all__ = ["owner_tag", "owner_alive", "clear_dead"]
