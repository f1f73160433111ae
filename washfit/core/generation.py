"""An output folder's files as one generation: built aside, moved into place together, checked.

``washfit analyze`` (and ``washfit report``) never write their outputs one by one over the
previous ones: a new set is built in ``OUT_DIR/.washfit-staging/`` (the files kept from the
previous set hard-linked into it, :meth:`Generation.adopt`), then :meth:`Generation.commit` writes
its manifest ``generation.json`` (the generation's id and the sha256 of every file), renames the
folder to ``.washfit-commit/`` (the commit point: one rename) and moves each file into place,
``generation.json`` last. A failure before the commit point (full disk, exception, kill -9)
leaves the previous generation as it was; the next writer removes the staging folder. A kill
during the moves is finished by the next writer (:func:`recover`, which rolls the commit forward),
and until then :func:`check` names the folder as incomplete.

Readers (``washfit report``, ``washfit.open_results``) call :func:`check`: each file of the
manifest must be there with its sha256, and no output of another generation may lie beside them.

Every function expects the caller to hold the folder's lock (:mod:`washfit.campaign.lock`), except
:func:`check`, which only reads.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import shutil
import time
from pathlib import Path

from washfit.core.atomic import _fsync_dir, write_json

__all__ = [
    "COMMITTING",
    "MANIFEST",
    "OUTPUTS",
    "STAGING",
    "Generation",
    "GenerationWarning",
    "check",
    "manifest",
    "recover",
]

#: The manifest of the generation in place: ``{"generation", "created", "washfit", "command",
#: "files": {path: sha256}}`` (data_schema/generation.schema.json).
MANIFEST = "generation.json"
#: The folder a generation is built in (removed by the next writer when left by a killed run).
STAGING = ".washfit-staging"
#: The complete generation being moved into place (finished by the next writer).
COMMITTING = ".washfit-commit"
#: Every file name a generation may hold (``fits/`` holds the per-fit JSON files): an output of
#: these names that the generation in place does not list is left from another one.
OUTPUTS = (
    "runs.csv",
    "runs.nc",
    "growth.nc",
    "constants.json",
    "groups.csv",
    "gcheck.csv",
    "stability.json",
    "summary.json",
    "report.html",
    "report.pdf",
    "scans.csv",
    "series.csv",
    "profiles.json",
    "profiles_spectra.json",
    "spectra.nc",
)


class GenerationWarning(UserWarning):
    """An output folder's files are not one complete generation (``washfit.open_results``)."""


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def manifest(out_dir):
    """The manifest of the generation in `out_dir`, or None when there is none (or unreadable).

    Parameters
    ----------
    out_dir : str or path-like
        An output folder. [-]

    Returns
    -------
    dict or None
        ``{"generation", "created", "files", ...}``. [-]
    """
    try:
        data = json.loads((Path(out_dir) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("files"), dict):
        return None
    return data


def _outputs_present(out_dir):
    # The output files of `out_dir` by relative path, whichever generation wrote them.
    out_dir = Path(out_dir)
    found = [n for n in OUTPUTS if (out_dir / n).is_file()]
    fits = out_dir / "fits"
    if fits.is_dir():
        found += [f"fits/{p.name}" for p in sorted(fits.glob("*.json")) if p.is_file()]
    return found


def check(out_dir):
    """Whether the outputs of `out_dir` are one complete generation.

    Parameters
    ----------
    out_dir : str or path-like
        An output folder. [-]

    Returns
    -------
    generation : str or None
        The id of the generation in place; None when the folder has no manifest (written by a
        washfit before generations, or by hand: nothing can be checked). [-]
    problems : list of str
        One sentence per file that is missing, differs from its sha256 in the manifest or is
        not listed in it (left from another generation), and one for an interrupted commit;
        empty when the folder is one generation. [-]
    """
    out_dir = Path(out_dir)
    problems = []
    if (out_dir / COMMITTING).is_dir():
        problems.append(
            f"{COMMITTING}/: a washfit analyze was stopped while moving its outputs into place "
            "(run washfit analyze again: it finishes the move)"
        )
    man = manifest(out_dir)
    if man is None:
        return None, problems
    gen = str(man.get("generation"))
    files = man["files"]
    for rel, digest in sorted(files.items()):
        path = out_dir / rel
        try:
            same = _sha256(path) == digest
        except FileNotFoundError:
            problems.append(f"{rel} is missing (generation {gen} lists it)")
            continue
        except OSError as exc:
            problems.append(f"{rel} cannot be read ({exc.strerror or exc})")
            continue
        if not same:
            problems.append(f"{rel} differs from the one generation {gen} wrote (changed since)")
    for rel in _outputs_present(out_dir):
        if rel not in files:
            problems.append(f"{rel} is not of generation {gen} (left from another)")
    return gen, problems


def recover(out_dir):
    """Finish or discard what a killed writer left in `out_dir`; the caller holds the lock.

    A complete generation being moved into place (``.washfit-commit/``) is moved the rest of the
    way; a generation still being built (``.washfit-staging/``) is removed, as are the
    temporary files of interrupted atomic writes (``.<name>.*.tmp``) in the folder, ``fits/``
    and ``cache/``.

    Parameters
    ----------
    out_dir : str or path-like
        An output folder. [-]

    Returns
    -------
    list of str
        What was done, one sentence each (for the log). [-]

    Raises
    ------
    OSError
        When the folder cannot be written.
    """
    out_dir = Path(out_dir)
    done = []
    if (out_dir / COMMITTING).is_dir():
        _roll_forward(out_dir)
        done.append("finished moving the outputs of an interrupted analysis into place")
    if (out_dir / STAGING).exists():
        shutil.rmtree(out_dir / STAGING, ignore_errors=True)
        done.append(f"removed {STAGING}/, the unfinished outputs of an interrupted run")
    removed = 0
    for folder in (out_dir, out_dir / "fits", out_dir / "cache", out_dir / "cache" / "runs"):
        try:
            names = [e.name for e in os.scandir(folder) if e.is_file(follow_symlinks=False)]
        except OSError:
            continue
        for name in names:
            if name.startswith(".") and name.endswith(".tmp"):
                with contextlib.suppress(FileNotFoundError):
                    (folder / name).unlink()
                    removed += 1
    if removed:
        done.append(f"removed {removed} temporary file(s) of interrupted writes")
    return done


def _roll_forward(out_dir):
    # Move the committed generation's files into place; idempotent, so a kill in here is
    # finished by the next call. The manifest in place is still the previous generation's until
    # the last step: it says which of its outputs the new generation drops.
    commit = out_dir / COMMITTING
    new = manifest(commit)
    if new is None:  # its manifest was moved already: only the folder is left
        shutil.rmtree(commit, ignore_errors=True)
        return
    old = manifest(out_dir)
    stale = set(_outputs_present(out_dir)) | set((old or {}).get("files", {}))
    for rel in new["files"]:
        src, dst = commit / rel, out_dir / rel
        if src.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not (dst.exists() and os.path.samefile(src, dst)):
                os.replace(src, dst)
    for rel in sorted(stale - set(new["files"]) - {MANIFEST}):
        with contextlib.suppress(FileNotFoundError):
            (out_dir / rel).unlink()
    if (out_dir / "fits").is_dir():
        _fsync_dir(out_dir / "fits")
    os.replace(commit / MANIFEST, out_dir / MANIFEST)
    _fsync_dir(out_dir)
    shutil.rmtree(commit, ignore_errors=True)


class Generation:
    """A new generation of `out_dir`'s outputs, built in ``out_dir/.washfit-staging``.

    Parameters
    ----------
    out_dir : str or path-like
        The output folder (its lock held by the caller). [-]
    generation : str, optional
        Its id (see :attr:`id`). [-]

    Attributes
    ----------
    dir : pathlib.Path
        Where the writers write (the same relative paths as in `out_dir`). [-]
    id : str
        The generation's id: `generation`, or a new one (UTC time and 8 random hex digits);
        ``washfit report`` keeps the id of the results it rebuilds the report from. [-]
    previous : dict or None
        The manifest of the generation in place when this one began. [-]
    """

    def __init__(self, out_dir, generation=None):
        self.out_dir = Path(out_dir)
        self.dir = self.out_dir / STAGING
        self.previous = None
        self.id = generation or (
            time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + secrets.token_hex(4)
        )

    def begin(self):
        """Clear what a killed writer left (:func:`recover`) and create the staging folder.

        Returns
        -------
        list of str
            What :func:`recover` did. [-]
        """
        done = recover(self.out_dir)
        self.dir.mkdir()
        self.previous = manifest(self.out_dir)
        return done

    def adopt(self, rel, sha256=None):
        """Take file `rel` of the generation in place into this one, unchanged (a hard link).

        Parameters
        ----------
        rel : str
            Path relative to the folder. [-]
        sha256 : str, optional
            The digest it must have; default: the one the manifest in place gives it (any
            content when there is no manifest). [-]

        Returns
        -------
        bool
            False (nothing adopted) when the file is missing or its content is not the one
            expected: it was changed since it was written. [-]

        Raises
        ------
        OSError
            When the staging folder cannot be written.
        """
        src, dst = self.out_dir / rel, self.dir / rel
        if not src.is_file():
            return False
        if sha256 is None and self.previous is not None:
            sha256 = self.previous["files"].get(rel)
            if sha256 is None:
                return False  # not of the generation in place
        if sha256 is not None and _sha256(src) != sha256:
            return False
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(src, dst)
        except FileExistsError:
            return True
        except OSError:  # a filesystem without hard links: a copy (same bytes, same mtime)
            shutil.copy2(src, dst)
        return True

    def has(self, rel):
        """Whether this generation holds `rel` so far."""
        return (self.dir / rel).is_file()

    def files(self):
        """The relative paths of the files of this generation so far, sorted."""
        return sorted(
            p.relative_to(self.dir).as_posix()
            for p in self.dir.rglob("*")
            if p.is_file() and not p.name.startswith(".") and p.name != MANIFEST
        )

    def commit(self, command=None):
        """Write the manifest and move the generation into place.

        Parameters
        ----------
        command : str, optional
            The command that wrote it. [-]

        Returns
        -------
        dict
            The manifest. [-]

        Raises
        ------
        OSError
            When the manifest cannot be written (the previous generation is then intact) or a
            file cannot be moved (the next writer finishes the move).
        """
        files = {rel: _sha256(self.dir / rel) for rel in self.files()}
        man = {
            "generation": self.id,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "washfit": _version(),
            "command": command,
            "files": files,
        }
        write_json(self.dir / MANIFEST, man)
        os.rename(self.dir, self.out_dir / COMMITTING)  # the commit point
        _fsync_dir(self.out_dir)
        _roll_forward(self.out_dir)
        return man

    def abort(self):
        """Remove the staging folder (the generation in place is untouched)."""
        shutil.rmtree(self.dir, ignore_errors=True)


def _version():
    from washfit import __version__

    return __version__
