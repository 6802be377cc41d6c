"""The campaign journal: completed batches kept on disk, so an interrupted campaign resumes.

A campaign run from the command line appends every batch that comes back to
``journal.bin`` in a *pending folder* beside its destination,
``<parent>/.quadsym-pending-<name>/``, fsynced batch by batch.  An interrupt (Ctrl-C,
SIGTERM, SIGHUP), a kill -9 or a lost node leaves the folder; the same command with
``--resume`` reads the complete batches back, flies only the others, and writes the same
``runs.csv`` and summary (``wall_s`` aside) as an uninterrupted run, since a batch's
results are deterministic and are stored exactly (float64, no text round trip).  The
folder is removed once the output set is in place.

Record format (little-endian): ``b"QSJ1"``, start, end, payload length (3 x uint64),
the payload's SHA-256 (32 bytes), the payload (an ``.npz`` of the batch's draws and
accumulators and a JSON ``meta`` array; read with ``allow_pickle=False``).  A record cut
short by a kill, or one whose checksum does not match, ends the journal there: the batches
before it are kept, the rest is flown again.

``campaign.json`` holds the fingerprint of everything that decides the results (the
campaign's arguments, the resolved parameters, quadsym's version); ``--resume`` with
other arguments is refused with one line naming what differs.  A lock (``flock`` on
``lock``) keeps two live runs from writing one journal.
"""
import fcntl
import hashlib
import io
import json
import os
import shutil
import struct
from pathlib import Path

import numpy as np

from .. import __version__
from .spec import CampaignError

PREFIX = ".quadsym-pending-"
#: The journal of the campaign this process is running, and the command that resumes it
#: (for the interrupt watchdog's line: see :func:`kept_line`).
ACTIVE = {}
MAGIC = b"QSJ1"
_HEAD = struct.Struct("<4sQQQ32s")


def pending_folder(dest):
    """The pending folder of a destination.

    Parameters
    ----------
    dest : path
        The resolved destination folder.

    Returns
    -------
    pathlib.Path
        ``<parent>/.quadsym-pending-<name>``.
    """
    dest = Path(dest)
    return dest.parent / f"{PREFIX}{dest.name}"


def fingerprint(settings):
    """The SHA-256 of ``settings`` as canonical JSON, with quadsym's version.

    Parameters
    ----------
    settings : dict
        Everything that decides a campaign's results (JSON-able; others shown by str).

    Returns
    -------
    str
        The hex digest.
    """
    text = json.dumps({"settings": settings, "quadsym": __version__}, sort_keys=True,
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _encode(out):
    """One batch as three arrays: the draws (names x b), the accumulators (loops x b x
    NACC) and a JSON ``meta`` (draw names, errors), in an ``.npz``."""
    draws, results = out
    names = None if draws is None else list(draws)
    d = (np.zeros((0, 0)) if draws is None
         else np.stack([np.asarray(draws[k], dtype=float) for k in names]))
    acc = np.stack([np.asarray(a, dtype=float) for a, _ in results])
    meta = {"draws": names, "errors": [e for _, e in results]}
    buf = io.BytesIO()
    np.savez(buf, draws=d, acc=acc, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    return buf.getvalue()


def _decode(payload):
    with np.load(io.BytesIO(payload), allow_pickle=False) as z:
        meta = json.loads(bytes(z["meta"]).decode())
        d, acc = z["draws"], z["acc"]
    draws = None if meta["draws"] is None else {k: d[i] for i, k in enumerate(meta["draws"])}
    return draws, [(acc[i], err) for i, err in enumerate(meta["errors"])]


def read_records(path):
    """The complete, intact records of a journal file, and the offset where they end.

    Parameters
    ----------
    path : path
        ``journal.bin``.

    Returns
    -------
    records : dict
        ``(start, end)`` -> ``(draws or None, [(acc, error)] per controller)``.
    good : int
        The byte offset after the last intact record (a torn tail starts there).
    """
    records, good = {}, 0
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return records, 0
    pos = 0
    while pos + _HEAD.size <= len(data):
        magic, start, end, n, digest = _HEAD.unpack_from(data, pos)
        body = data[pos + _HEAD.size: pos + _HEAD.size + n]
        if magic != MAGIC or len(body) != n or hashlib.sha256(body).digest() != digest:
            break
        try:
            records[(int(start), int(end))] = _decode(body)
        except Exception:    # an intact checksum over undecodable bytes: stop trusting here
            break
        pos += _HEAD.size + n
        good = pos
    return records, good


class Journal:
    """The journal of one campaign destination (module doc).

    Use :meth:`open`; then :attr:`records` holds the batches kept from an interrupted
    run (empty unless resuming), :meth:`append` keeps each new batch, :meth:`discard`
    removes the folder once the outputs are in place and :meth:`close` leaves it for a
    later ``--resume``.

    Parameters
    ----------
    folder : pathlib.Path
        The pending folder.
    lock_fd : int
        The descriptor holding the folder's lock.
    records : dict
        The batches kept from an interrupted run (``(start, end)`` -> batch result).
    handle : file
        ``journal.bin``, open for appending after the last intact record.
    """

    def __init__(self, folder, lock_fd, records, handle):
        self.folder = folder
        self._lock = lock_fd
        self.records = records
        self._fh = handle
        self._kept = sum(e - s for s, e in records)     # draws on disk, intact

    @classmethod
    def open(cls, dest, settings, resume):
        """Open (or start) the journal of ``dest`` for a campaign of ``settings``.

        Parameters
        ----------
        dest : path
            The campaign's resolved destination folder (``OutputSet.dest``).
        settings : dict
            Everything that decides the results (JSON-able), fingerprinted.
        resume : bool
            Continue a journal left by an interrupted run of the same settings (if there
            is none, start afresh); otherwise any journal there is replaced.

        Returns
        -------
        (Journal or None, str or None)
            The journal (None when another live run holds it: this run keeps none), and a
            line to tell the user (or None).

        Raises
        ------
        CampaignError
            ``resume`` and the journal there was written with other settings.
        """
        folder = pending_folder(dest)
        folder.mkdir(parents=True, exist_ok=True)
        lock = os.open(folder / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(lock)
            return None, (f"another campaign is keeping a journal in {folder}; this run "
                          "keeps none (an interrupt will keep nothing)")
        fp = fingerprint(settings)
        meta_path, jpath = folder / "campaign.json", folder / "journal.bin"
        note, records, good = None, {}, 0
        try:
            old = json.loads(meta_path.read_text())
        except (FileNotFoundError, ValueError):
            old = None
        if resume and old is not None and old.get("fingerprint") != fp:
            os.close(lock)
            was, now = old.get("settings", {}), json.loads(json.dumps(settings, default=str))
            diff = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k)) or ["quadsym version"]
            raise CampaignError(f"--resume: the journal in {folder} is of a campaign with other "
                                f"arguments ({', '.join(diff)} differ); run the same command as "
                                "before, or drop --resume to start afresh")
        if resume and old is not None:
            records, good = read_records(jpath)
            note = (f"resuming: {sum(e - s for s, e in records)} draws of {len(records)} "
                    f"batches from the journal in {folder}")
        elif resume:
            note = f"--resume: no interrupted campaign journal in {folder}; starting afresh"
        elif old is not None or jpath.exists():
            note = f"replacing the unfinished campaign journal in {folder} (--resume continues one)"
        fh = open(jpath, "r+b" if good else "wb")
        fh.truncate(good)
        fh.seek(good)
        _fsync(fh)
        tmp = meta_path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"fingerprint": fp, "settings": settings}, sort_keys=True,
                                  default=str, indent=1))
        os.replace(tmp, meta_path)
        return cls(folder, lock, records, fh), note

    def append(self, key, out):
        """Keep one batch: its record appended and fsynced before this returns.

        Parameters
        ----------
        key : (int, int)
            ``(start, end)`` of the batch.
        out : tuple
            ``(draws or None, [(acc, error)] per controller)`` as
            :func:`quadsym.campaign.batches.fly_batch` returns it.
        """
        payload = _encode(out)
        self._fh.write(_HEAD.pack(MAGIC, key[0], key[1], len(payload),
                                  hashlib.sha256(payload).digest()) + payload)
        _fsync(self._fh)
        self._kept += key[1] - key[0]       # counted once it is on disk

    def kept_hint(self, n, command, then="; resume with: ", flights_per_draw=None):
        """``"; K/N draws are kept in the journal FOLDER; resume with: COMMAND"``, or "" when
        nothing is kept: the end of the line that tells the user what an ended run kept.

        Parameters
        ----------
        n : int
            The campaign's draws.
        command : str
            The command that resumes.
        then : str
            The words between the folder and the command.
        flights_per_draw : int, optional
            Also say the flights (draws times controllers).

        Returns
        -------
        str
            The text, or "".
        """
        k = self._kept
        if not k:
            return ""
        flights = f" ({k * flights_per_draw} flights)" if flights_per_draw else ""
        return f"; {k}/{n} draws{flights} are kept in the journal {self.folder}{then}{command}"

    def close(self):
        """Leave the journal for a later ``--resume`` (release the lock)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def discard(self):
        """Remove the pending folder (the outputs are in place)."""
        self.close()
        shutil.rmtree(self.folder, ignore_errors=True)


def kept_line():
    """``"; kept K draws ... resume with: ..."`` for the journal this process keeps, or "".

    Returns
    -------
    str
        :meth:`Journal.kept_hint` of the active journal (its draws and resume command),
        or "" when this process keeps no journal or the journal keeps nothing.
    """
    jr = ACTIVE.get("journal")
    return "" if jr is None else jr.kept_hint(ACTIVE["n"], ACTIVE["command"])


def _fsync(fh):
    fh.flush()
    os.fsync(fh.fileno())
