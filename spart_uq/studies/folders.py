"""The output folder of a study run: claimed, locked, listed, and cleared by --fresh.

A run writes only inside its folder, holds the folder's lock from the moment it
claims it to its report, and keeps a list of the files it wrote
(``spart-run.json``).  ``--fresh`` removes the files of that list and nothing
else: a user's own files in the folder (notes, other tables, the study file
itself) stay, whatever their names (GH issue 20).
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
from pathlib import Path

from ..runner import ExecutionError, StaleRunError
from ..runner.store import CHUNKS_DIR, MANIFEST_NAME, folder_lock, os_error_reason
from .config import StudyError, parse_study

#: The list of the files a run wrote, relative to its folder.
RUN_FILES = "spart-run.json"
_FORMAT = 1
_LIST_MAX = 64 << 20  # bytes: a larger spart-run.json is not ours (never read whole)


def out_folder(out, study):
    """The output folder of ``study``: ``out``, or ``outputs/<name>`` if None.

    Raises ValueError for an empty ``out`` (an unset shell variable, ``--out ""``),
    which would otherwise be the current folder.
    """
    if out is None:
        return Path("outputs") / study.name
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out: must be a folder path; got {type(out).__name__}")
    if not str(os.fspath(out)).strip():
        raise ValueError("--out: empty folder name (an unset variable?); give a folder, "
                         "or leave --out out for outputs/<study name>")
    return Path(out)


def variant_folder(out_dir, name):
    """``out_dir/variants/<name>``, checked to resolve inside ``out_dir``."""
    folder = Path(out_dir) / "variants" / name
    inside(out_dir, folder, f"variants: name {name!r}")
    return folder


def inside(out_dir, path, what):
    """Raise ValueError unless ``path`` resolves inside ``out_dir`` (links followed)."""
    root = Path(out_dir).resolve()
    target = Path(path).resolve()
    if target != root and root not in target.parents:
        raise ValueError(f"{what}: {path} would lie outside the output folder {out_dir}")


@contextlib.contextmanager
def claim(study, out_dir, fresh, study_path):
    """Hold ``out_dir`` for a whole run: lock, stale check or --fresh, file list.

    The lock (:func:`~spart_uq.runner.store.folder_lock`) is taken before
    anything in the folder is read or removed, so a second run into it is
    refused in one line and touches nothing.  On leaving, also after an error
    or an interrupt, the files the run wrote are added to :data:`RUN_FILES`.
    """
    out_dir = Path(out_dir)
    for name, *_ in study.variants[1:]:
        variant_folder(out_dir, name)
    _mkdir(out_dir)
    with folder_lock(out_dir, hold=True):
        if fresh:
            clear_run(out_dir, study_path)
        else:
            check_folder(study, out_dir)
        names = [name for name, *_ in study.variants[1:]]
        before = _snapshot(out_dir, names)
        if fresh:  # at once: a fresh run interrupted now resumes without --fresh
            copy_study(study_path, out_dir)
        try:
            yield out_dir
        except BaseException:
            with contextlib.suppress(ExecutionError):  # the run's own error goes on
                _record(out_dir, names, before, study_path)
            raise
        _record(out_dir, names, before, study_path)


def _mkdir(out_dir):
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ExecutionError(f"cannot create the output folder {out_dir}: "
                             f"{e.strerror or e}") from None


def check_folder(study, out_dir):
    """Refuse a folder that holds another study's results (StaleRunError).

    A run keeps a copy of its study file in the folder (``study.toml``); a
    folder whose copy differs from ``study`` in what the runs depend on
    (:meth:`~.config.Study.run_spec`: seed, method, inputs, design, scenarios,
    model) belongs to another study.  A copy that differs only in comments,
    description, outputs other than G, or analysis settings (num_resamples,
    conf_level, convergence) is this study: its runs are reused and the
    analysis, tables and report made anew.  Chunked studies are also checked chunk folder by
    chunk folder (:func:`~spart_uq.runner.run_chunks`); this check covers the
    deterministic table and the tables, figures and report around the chunks.
    """
    kept = out_dir / "study.toml"
    try:
        old = _read_small(kept) if kept.is_file() else None
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise StaleRunError(f"{out_dir}: cannot read its study.toml ({e}); use --fresh to "
                            "start over or another --out") from None
    if old is None or old == study.source:
        return
    try:
        earlier = parse_study(old)
    except (StudyError, ValueError, TypeError):
        earlier = None
    if earlier is not None and earlier.fingerprint() == study.fingerprint():
        return  # comments, description, analysis settings: the runs are reused
    was = _describe(earlier) if earlier is not None else "another study file"
    now = _describe(study)
    what = (f"{was}, not of {study.path} ({now})" if was != now else
            f"an earlier version of {study.path}, whose inputs, design, scenarios or "
            "model differ (an edit of comments, description, outputs or analysis "
            "settings alone would reuse the runs)")
    raise StaleRunError(f"{out_dir} holds the results of {what}; use --fresh to start "
                        "over or another --out")


def _read_small(path, limit=1 << 20):
    """A study copy's text, refused above ``limit`` bytes (it is not ours then)."""
    with open(path, "rb") as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"larger than {limit} bytes")
    return data.decode("utf-8")


def _describe(study):
    """A study in a few words: name, method and seed."""
    return f"study '{study.name}' ({study.method}, seed {study.seed})"


def clear_run(out_dir, study_path=None):
    """``--fresh``: delete the files an earlier run wrote in ``out_dir``, nothing else.

    Those are the files named in its :data:`RUN_FILES`; a folder of a spart_uq
    from before that list loses only its chunk files and samples.parquet (its
    tables, figures and report are overwritten by the new run).  The study file
    being run is never removed, nor anything outside ``out_dir``; folders left
    empty (chunks, variants) are removed.  The caller holds the folder's lock.
    """
    out_dir = Path(out_dir)
    listed = read_run_files(out_dir)
    rels = listed if listed is not None else _legacy_files(out_dir)
    keep = Path(study_path).resolve() if study_path is not None else None
    for rel in sorted(rels) + ([RUN_FILES] if listed is not None else []):
        p = _listed_path(out_dir, rel)
        if p is None or (keep is not None and p.resolve() == keep):
            continue
        try:
            if p.is_symlink() or p.is_file():
                p.unlink()
        except FileNotFoundError:
            pass
        except OSError as e:
            raise ExecutionError(f"--fresh: cannot remove {p}: {os_error_reason(e)}") from None
    _prune(out_dir, rels)


def read_run_files(out_dir):
    """The relative paths in ``out_dir``'s :data:`RUN_FILES`, or None if it has none."""
    path = Path(out_dir) / RUN_FILES
    if not path.is_file():
        return None
    try:
        if path.stat().st_size > _LIST_MAX:
            raise ValueError("too large")
        files = json.loads(path.read_text(encoding="utf-8"))["files"]
        if not all(isinstance(f, str) for f in files):
            raise ValueError("not a list of paths")
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise StaleRunError(f"{path} is unreadable ({e}); remove the folder's results "
                            "yourself or use another --out") from None
    return set(files)


def _listed_path(out_dir, rel):
    """``out_dir/rel`` if ``rel`` is a plain relative path that stays inside, else None."""
    parts = Path(rel).parts
    if not parts or Path(rel).is_absolute() or any(p in ("", ".", "..") for p in parts):
        return None
    p = out_dir / rel
    try:
        inside(out_dir, p.parent, "listed file")
    except ValueError:
        return None
    return p


def _legacy_files(out_dir):
    """What --fresh removes where no :data:`RUN_FILES` exists: the chunk and chain
    files, samples.parquet and posterior.parquet of the folder and of its variants
    (each where a chunks or chain manifest is)."""
    rels = set()
    roots = [Path(".")]
    variants = out_dir / "variants"
    if variants.is_dir() and not variants.is_symlink():
        roots += [Path("variants") / d.name for d in variants.iterdir()
                  if d.is_dir() and not d.is_symlink()]
    for root in roots:
        if not any((out_dir / root / sub / MANIFEST_NAME).is_file() for sub in ("chunks",
                                                                                  "chain")):
            continue  # no run of ours there
        for sub in _RUN_SUBDIRS:
            folder = out_dir / root / sub
            if folder.is_dir() and not folder.is_symlink():
                rels |= {(root / sub / f.name).as_posix() for f in folder.iterdir()
                         if _chunk_file(f"{sub}/{f.name}")}
        rels |= {(root / n).as_posix() for n in ("samples.parquet", "samples.parquet.tmp",
                                                 "posterior.parquet")}
    return rels


#: Subfolders whose files a run writes by its own rules: the runner's chunks, a
#: calibration's chain (manifest.json, segment-*.npz) and the samples.parquet
#: dataset (part-*.parquet, hard links of the chunks), with their temporary files.
_RUN_SUBDIRS = (CHUNKS_DIR, "chain", "samples.parquet", "samples.parquet.tmp")


def _chunk_file(rel):
    """Whether ``rel`` names a file of a chunks or chain folder written by a run
    (a chunk, its checksum, a chain segment, the manifest or their temporary files)."""
    p = Path(rel)
    name = p.name.lstrip(".")
    return p.parent.name in _RUN_SUBDIRS and (
        name.startswith((MANIFEST_NAME, "chunk-", "segment-", "part-")))


def _prune(out_dir, rels):
    """Remove the folders of ``rels`` that are left empty, deepest first."""
    dirs = {parent for rel in rels for parent in Path(rel).parents if parent != Path(".")}
    for d in sorted(dirs, key=lambda p: -len(p.parts)):
        with contextlib.suppress(OSError):
            (out_dir / d).rmdir()  # only if empty


def _snapshot(out_dir, variant_names):
    """Identity (inode, size, mtime) of each file a run may write: the folder's own
    files, its chunks, and those of its variants' folders."""
    seen = {}
    roots = [Path(".")] + [Path("variants") / n for n in variant_names]
    for root in roots:
        for sub in (root, *(root / d for d in _RUN_SUBDIRS)):
            with contextlib.suppress(OSError):
                for entry in os.scandir(out_dir / sub):
                    if entry.is_file(follow_symlinks=False):
                        st = entry.stat(follow_symlinks=False)
                        seen[(sub / entry.name).as_posix()] = (st.st_ino, st.st_size,
                                                               st.st_mtime_ns)
    return seen


def _record(out_dir, variant_names, before, study_path):
    """Write :data:`RUN_FILES`: the files this run created or changed, its chunks,
    and those of the earlier list that are still there (a resumed run's)."""
    after = _snapshot(out_dir, variant_names)
    files = {rel for rel, sig in after.items() if before.get(rel) != sig}
    files |= {rel for rel in after if _chunk_file(rel)}
    with contextlib.suppress(StaleRunError):
        files |= {rel for rel in (read_run_files(out_dir) or ()) if rel in after}
    files.discard(RUN_FILES)
    if study_path is not None:
        keep = Path(study_path).resolve()
        files = {rel for rel in files if (out_dir / rel).resolve() != keep}
    text = json.dumps({"format": _FORMAT, "files": sorted(files)}, indent=1)
    tmp = out_dir / f".{RUN_FILES}.tmp-{os.getpid()}"
    try:
        tmp.write_text(text + "\n", encoding="utf-8")
        os.replace(tmp, out_dir / RUN_FILES)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise ExecutionError(f"cannot write {out_dir / RUN_FILES}: {os_error_reason(e)}") \
            from None


def copy_study(path, out_dir):
    """Keep a copy of the study file as ``out_dir/study.toml`` (unless it is that file)."""
    target = Path(out_dir) / "study.toml"
    with contextlib.suppress(OSError):
        if target.exists() and os.path.samefile(path, target):
            return  # the study file itself lives there (--out . beside study.toml)
    try:
        shutil.copyfile(path, target)
    except OSError as e:
        raise ExecutionError(f"cannot write {target}: {os_error_reason(e)}") from None
