"""A lab pack: one run's trained networks and stage files, packed once by a teacher and
unpacked on every student machine, so that a lab reads every notebook at the full profile's
quality without training anything.

The teacher runs the profile once (``make reports PROFILE=full``, the night before), then
``make lab-pack`` (``python -m pedphone_lib lab-pack --profile full``) writes one zip file: the
run's stage folder (``data/work/<profile>-s<seed>/``: the pose and gaze networks, the exemplar
SVMs, the estimates, the GPDMs, the caches of the real photos), the landmark cache of the
Stanford 40 photos, and (unless ``--no-data``) the synthetic corpora, with a manifest of the
commit, profile, seed, the profile's settings keys and every file's size and sha256.  A
student's ``make lab-unpack PACK=...`` checks every file against the manifest before it places
any, so a damaged or edited pack is refused whole.  The stages then find their checkpoints and
caches under the same keys and skip the training; every stage still runs from scratch without
a pack, and a stage whose settings or data differ from the pack's trains again, as it would
with no pack.

The pack holds only what the workbook reads without running code (weights-only torch
checkpoints, ``.npz`` arrays read without pickles, JSON, images and video), and unpacking
never replaces a file that differs from the pack's unless asked to (``--overwrite``), nor
deletes anything.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from . import paths, profiles
from .io import atomic_path
from .keys import file_digest, json_key
from .runner import commit_id

PACK_FORMAT = 1
MANIFEST = "lab-pack.json"
# What the stages write; anything else in a pack is refused.
ALLOWED_SUFFIXES = (".pt", ".npz", ".json", ".jsonl", ".jpg", ".png", ".mp4", ".csv", ".md")
# Already compressed: stored as they are.
STORED_SUFFIXES = (".jpg", ".png", ".mp4", ".npz")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)     # every entry's date: the same files give the same bytes
MAX_MANIFEST_BYTES = 16 << 20
LANDMARKS = "work/landmarks"         # the landmark detections of the Stanford 40 photos (any profile)


class LabPackError(ValueError):
    """A pack that cannot be written or unpacked; the message says which file and why."""


def settings_keys(profile: str) -> dict[str, str]:
    """A key of each section of the profile's settings: what a pack was trained with."""
    return {s: json_key(profiles.settings(profile, s)) for s in profiles.SECTIONS}


def pack_members(profile: str, seed: int, data: bool = True) -> list[str]:
    """The files a pack of one run holds, as paths relative to the data root (sorted).

    Raises :class:`~pedphone_lib.paths.MissingStageOutput` naming the notebook to run when a
    stage artefact of :data:`~pedphone_lib.paths.ARTEFACTS` is missing (the pack would leave
    that stage to train), :class:`LabPackError` for a link or a file of a kind a pack does not
    hold."""
    for name in paths.ARTEFACTS:
        paths.require_artefact(profile, seed, name, f"the run's {name.replace('_', ' ')}")
    root, run = paths.data_root(), paths.run_name(profile, seed)
    folders = [root / "work" / run, root / LANDMARKS] + ([root / "synthetic" / run] if data else [])
    out = []
    for folder in folders:
        for p in sorted(folder.rglob("*")) if folder.is_dir() else ():
            if p.is_symlink():
                raise LabPackError(f"{p}: a link; a pack holds plain files only")
            if not p.is_file() or p.name.startswith("."):     # folders; a half-written temporary file
                continue
            if p.suffix not in ALLOWED_SUFFIXES:
                raise LabPackError(f"{p}: a pack holds only files of the kinds {', '.join(ALLOWED_SUFFIXES)}")
            out.append(p.relative_to(root).as_posix())
    return sorted(out)


def write_pack(out: Path | str, profile: str = "full", seed: int = 0, data: bool = True,
               overwrite: bool = False) -> dict:
    """Write the pack of one run to ``out`` (a .zip file, written whole or not at all) and
    return its manifest.  Raises :class:`~pedphone_lib.paths.MissingStageOutput` when the run
    has not trained its networks yet, :class:`LabPackError` when ``out`` exists (unless
    ``overwrite``)."""
    paths.check_profile(profile)
    out, root = Path(out), paths.data_root()
    if out.suffix != ".zip":
        raise LabPackError(f"lab pack {out}: the file name must end in .zip")
    if out.exists() and not overwrite:
        raise LabPackError(f"lab pack {out} exists; pass --overwrite to replace it")
    members = pack_members(profile, seed, data)
    manifest = {"format": PACK_FORMAT, "profile": profile, "seed": int(seed), "commit": commit_id(),
                "data": bool(data), "settings_keys": settings_keys(profile),
                "files": [{"path": m, "size": (root / m).stat().st_size, "sha256": file_digest(root / m).hex()}
                          for m in members]}
    with atomic_path(out) as tmp, zipfile.ZipFile(tmp, "w") as z:
        z.writestr(zipfile.ZipInfo(MANIFEST, ZIP_DATE), json.dumps(manifest, indent=1, sort_keys=True) + "\n",
                   compress_type=zipfile.ZIP_DEFLATED)
        for m in members:
            info = zipfile.ZipInfo(m, ZIP_DATE)
            info.compress_type = zipfile.ZIP_STORED if m.endswith(STORED_SUFFIXES) else zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with open(root / m, "rb") as src, z.open(info, "w") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
    return manifest


def _check_member(name: str) -> None:
    p = PurePosixPath(name)
    if p.is_absolute() or ".." in p.parts or "\\" in name or not p.parts:
        raise LabPackError(f"pack member {name!r}: not a plain relative path")
    if p.parts[0] not in ("work", "synthetic") or p.suffix not in ALLOWED_SUFFIXES:
        raise LabPackError(f"pack member {name!r}: a pack holds only work/ and synthetic/ files of the kinds "
                           f"{', '.join(ALLOWED_SUFFIXES)}")


def read_manifest(pack: Path | str) -> dict:
    """The manifest of ``pack``, checked against the pack's members (every member listed once,
    every listed file present, each a plain relative path of an allowed kind)."""
    pack = Path(pack)
    try:
        z = zipfile.ZipFile(pack)
    except (OSError, zipfile.BadZipFile) as e:
        raise LabPackError(f"lab pack {pack}: not a readable zip file ({e})") from None
    with z:
        names = z.namelist()
        if MANIFEST not in names:
            raise LabPackError(f"lab pack {pack}: no {MANIFEST}")
        if z.getinfo(MANIFEST).file_size > MAX_MANIFEST_BYTES:
            raise LabPackError(f"lab pack {pack}: {MANIFEST} is larger than {MAX_MANIFEST_BYTES} bytes")
        try:
            man = json.loads(z.read(MANIFEST))
        except ValueError as e:
            raise LabPackError(f"lab pack {pack}: {MANIFEST} is not JSON ({e})") from None
    if not isinstance(man, dict) or man.get("format") != PACK_FORMAT:
        raise LabPackError(f"lab pack {pack}: format {man.get('format') if isinstance(man, dict) else None!r}, "
                           f"this workbook reads format {PACK_FORMAT}")
    if man.get("profile") not in profiles.PROFILES or not isinstance(man.get("seed"), int):
        raise LabPackError(f"lab pack {pack}: profile {man.get('profile')!r} / seed {man.get('seed')!r} unknown")
    files = man.get("files")
    if not isinstance(files, list) or not all(isinstance(f, dict) and isinstance(f.get("path"), str)
                                              and isinstance(f.get("size"), int) and isinstance(f.get("sha256"), str)
                                              for f in files):
        raise LabPackError(f"lab pack {pack}: {MANIFEST} 'files' must list path, size and sha256 of each file")
    listed = [f["path"] for f in files]
    for name in listed:
        _check_member(name)
    members = [n for n in names if n != MANIFEST]
    if len(set(members)) != len(members) or len(set(listed)) != len(listed):
        raise LabPackError(f"lab pack {pack}: a file is listed or stored twice")
    if set(members) != set(listed):
        extra, missing = sorted(set(members) - set(listed)), sorted(set(listed) - set(members))
        raise LabPackError(f"lab pack {pack}: the files stored and listed differ (not listed: {extra[:3]}, "
                           f"missing: {missing[:3]})")
    return man


@dataclass
class Unpacked:
    """What :func:`unpack` did: files placed, files already there with the same bytes,
    sections whose settings differ from the pack's (their stages train again)."""
    profile: str
    seed: int
    placed: list[str] = field(default_factory=list)
    same: list[str] = field(default_factory=list)
    stale_sections: list[str] = field(default_factory=list)


def unpack(pack: Path | str, overwrite: bool = False) -> Unpacked:
    """Place the files of ``pack`` under the data root (``PEDPHONE_DATA``, default ``data/``).

    Every file is extracted to a temporary folder and checked against the manifest's size and
    sha256 before any is placed; a file already there with other bytes stops the unpacking
    (nothing placed) unless ``overwrite``.  Raises :class:`LabPackError`."""
    pack, root = Path(pack), paths.data_root()
    man = read_manifest(pack)
    done = Unpacked(man["profile"], man["seed"])
    mine = settings_keys(man["profile"])
    done.stale_sections = sorted(s for s, k in man.get("settings_keys", {}).items() if mine.get(s) != k)
    want = {f["path"]: f for f in man["files"]}
    clashes = [p for p, f in want.items() if (root / p).is_file() and ((root / p).stat().st_size != f["size"]
                                                                       or file_digest(root / p).hex() != f["sha256"])]
    if clashes and not overwrite:
        raise LabPackError(f"lab pack {pack}: {len(clashes)} file(s) under {root} differ from the pack's, e.g. "
                           f"{clashes[0]}; nothing was placed (pass --overwrite to replace them)")
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".lab-pack-", dir=root))
    try:
        with zipfile.ZipFile(pack) as z:
            for name, f in want.items():
                dst = tmp / name
                dst.parent.mkdir(parents=True, exist_ok=True)
                h = hashlib.sha256()
                size = 0
                with z.open(name) as src, open(dst, "wb") as out:
                    for block in iter(lambda: src.read(1 << 20), b""):
                        h.update(block)
                        size += len(block)
                        if size > f["size"]:
                            break
                        out.write(block)
                if size != f["size"] or h.hexdigest() != f["sha256"]:
                    raise LabPackError(f"lab pack {pack}: {name} does not match its manifest entry (size or "
                                       "sha256): the pack is damaged; nothing was placed")
        for name in want:
            final = root / name
            if final.is_file() and name not in clashes:
                done.same.append(name)
                continue
            final.parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp / name, final)
            done.placed.append(name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return done


def pack_cli(args) -> int:
    try:
        man = write_pack(args.out, args.profile, args.seed, data=not args.no_data, overwrite=args.overwrite)
    except (LabPackError, paths.MissingStageOutput) as e:
        print(f"error: {e}")
        return 1
    size = Path(args.out).stat().st_size
    print(f"lab pack {args.out}: {len(man['files'])} files, {size / 1e6:.1f} MB, profile {man['profile']}, seed "
          f"{man['seed']}, commit {man['commit']}")
    return 0


def unpack_cli(args) -> int:
    try:
        done = unpack(args.pack, overwrite=args.overwrite)
    except LabPackError as e:
        print(f"error: {e}")
        return 1
    print(f"lab pack {args.pack}: {len(done.placed)} files placed, {len(done.same)} already there, under "
          f"{paths.data_root()} (profile {done.profile}, seed {done.seed})")
    if done.stale_sections:
        print("note: this checkout's settings differ from the pack's in " + ", ".join(done.stale_sections)
              + ": the stages that read them train again")
    return 0


__all__ = ["LabPackError", "MANIFEST", "PACK_FORMAT", "Unpacked", "pack_members", "read_manifest", "settings_keys",
           "unpack", "write_pack"]
