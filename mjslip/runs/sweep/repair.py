"""Rebuilding a sweep's manifest from its episode files (``mjslip sweep --repair``).

A manifest can be lost (a sweep killed before its first write, a file
deleted or truncated by hand) or damaged (entries edited, duplicated). The
episode files are the ground truth: each carries its own manifest entry and
the checksum of its data in its Parquet metadata (``episode.simulate_episode``).

The rebuilt manifest keeps, for every episode id:

1. the manifest's own entry, if it is valid and (status "ok") its file still
   matches the entry's checksum; else
2. the entry stored in the episode file, if the file's data matches the
   checksum stored beside it (the file is intact); else
3. nothing: the file is reported as damaged and left in place, and the next
   sweep over that grid point runs the episode again and replaces it.

Valid "error" entries are kept (they have no file). Nothing intact is lost,
and no entry is ever invented: an entry comes from the manifest or from the
file the episode wrote.
"""

from __future__ import annotations

import json
from pathlib import Path

from mjslip.runs import logs
from mjslip.runs.sweep.grid import EPISODES_DIR
from mjslip.runs.sweep.manifest import MANIFEST, Manifest, entry_problem, sha256_file


def _manifest_items(out_dir: Path) -> tuple[list, str | None]:
    """The manifest's entries as far as they can be parsed, and why not all (or None)."""
    path = out_dir / MANIFEST
    if not path.is_file():
        return [], "no manifest"
    try:
        obj = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return [], "the manifest is not valid JSON"
    if not isinstance(obj, dict) or not isinstance(obj.get("episodes"), list):
        return [], "the manifest has no 'episodes' list"
    return obj["episodes"], None


def repair(out_dir: str | Path) -> dict:
    """Rebuild ``out_dir``'s manifest (see the module doc) and save it; returns a report:
    ``kept`` (entries kept from the manifest), ``recovered`` (rebuilt from files),
    ``dropped`` ([(entry, why)]), ``damaged`` (files left out) and ``manifest`` (why the
    manifest itself could not be read in full, or None).

    The caller holds the directory's lock.
    """
    out_dir = Path(out_dir)
    items, manifest_problem = _manifest_items(out_dir)
    entries: dict[str, dict] = {}
    dropped: list[tuple[str, str]] = []
    for index, item in enumerate(items):
        label = item.get("id") if isinstance(item, dict) and isinstance(item.get("id"),
                                                                         str) else None
        label = label or f"episode {index}"
        problem = entry_problem(item)
        if problem is None and item["status"] == "ok":
            path = out_dir / item["file"]
            if not path.is_file():
                problem = f"its file {item['file']} is missing"
            elif sha256_file(path) != item["sha256"]:
                problem = f"its file {item['file']} does not match the entry's checksum"
        if problem is None and item["id"] in entries:
            if item != entries[item["id"]]:
                problem = "a second, different entry with the same id (the first is kept)"
            else:
                problem = "a duplicate"
        if problem is not None:
            dropped.append((label, problem))
            continue
        entries[item["id"]] = item
    kept = len(entries)
    listed = {e["file"] for e in entries.values() if e["status"] == "ok"}
    recovered, damaged = [], []
    for path in sorted((out_dir / EPISODES_DIR).glob("*.parquet")):
        relative = f"{EPISODES_DIR}/{path.name}"
        if relative in listed:
            continue
        intact = logs.payload_intact(path)
        stored = logs.parquet_metadata(path).get("entry") if intact else None
        if not intact or entry_problem({**(stored or {}), "sha256": "0" * 64}) is not None:
            why = ("its data does not match the checksum in its metadata" if intact is False
                   else "it carries no manifest entry and data checksum (written by an "
                        "older mjslip)" if intact is None else "its stored entry is invalid")
            damaged.append((relative, why))
            continue
        if stored["file"] != relative:
            damaged.append((relative, f"its stored entry names another file, {stored['file']}"))
            continue
        if stored["id"] in entries and entries[stored["id"]]["status"] == "ok":
            damaged.append((relative, f"{stored['id']} is listed with another file"))
            continue
        entries[stored["id"]] = {**stored, "file": relative, "sha256": sha256_file(path)}
        recovered.append(stored["id"])
    manifest = Manifest(out_dir, list(entries.values()))
    manifest.save()
    return {"kept": kept, "recovered": recovered, "dropped": dropped, "damaged": damaged,
            "manifest": manifest_problem, "episodes": len(entries)}


def report_lines(report: dict) -> list[str]:
    """The repair report as lines for stderr."""
    lines = []
    if report["manifest"]:
        lines.append(f"repair: {report['manifest']}: rebuilt from the episode files")
    for label, why in report["dropped"]:
        lines.append(f"repair: dropped manifest entry {label}: {why}")
    for relative, why in report["damaged"]:
        lines.append(f"repair: left out {relative}: {why}; the sweep runs it again")
    lines.append(f"repair: {report['episodes']} episodes in the manifest ({report['kept']} "
                 f"kept, {len(report['recovered'])} recovered from their files, "
                 f"{len(report['dropped'])} entries dropped, {len(report['damaged'])} files "
                 "left out)")
    return lines
