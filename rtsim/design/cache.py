"""Evaluated genomes on disk: one JSON line per genome, appended atomically, read back on start.

The key is a hash of what determines the evaluation: the detector, its genes, the training budget
(frames per run, epochs, batch size, learning rate, seed) and the benchmark's version. A genome whose
key is in the cache is never trained again. Each record is written with one ``write`` on a file
opened for appending, and flushed to disk, so a record is either whole or (when a run is killed in
the middle of the write) a cut last line, which :meth:`GenomeCache.load` ignores.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from rtsim.errors import InputError

CACHE_VERSION = 2   # 2: the OF score became the two-sided typicality test


def genome_cache_key(detector: str, genes: dict, train: dict) -> str:
    from detectors.datasets import CACHE_VERSION as BENCH_VERSION

    content = {"v": CACHE_VERSION, "bench": BENCH_VERSION, "detector": detector,
               "genes": {k: genes[k] for k in sorted(genes)}, "train": {k: train[k] for k in sorted(train)}}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


class GenomeCache:
    """``get(key)`` / ``put(record)``; records are dicts with at least ``key``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() and self.path.is_dir():
            raise InputError("the genome cache is a file (JSON lines), and this is a folder",
                             file=self.path, field="--cache")
        self._records: dict[str, dict] = {}
        self.skipped_lines = 0
        self.load()

    def load(self) -> None:
        self._records.clear()
        self.skipped_lines = 0
        if not self.path.exists():
            return
        for line in self.path.read_text(encoding="utf-8").splitlines():
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                self.skipped_lines += 1      # a line cut short by an interrupted run
                continue
            if isinstance(rec, dict) and "key" in rec:
                self._records[rec["key"]] = rec
            else:
                self.skipped_lines += 1

    def __contains__(self, key: str) -> bool:
        return key in self._records

    def __len__(self) -> int:
        return len(self._records)

    def get(self, key: str) -> dict | None:
        return self._records.get(key)

    def records(self) -> list[dict]:
        return list(self._records.values())

    def put(self, record: dict) -> None:
        if "key" not in record:
            raise ValueError("a cache record needs a 'key'")
        if record["key"] in self._records:
            return
        line = (json.dumps(record, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            # a previous run killed mid-write may have left a cut line: start ours on a fresh one
            if os.fstat(fd).st_size and not self._ends_with_newline():
                line = b"\n" + line
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)
        self._records[record["key"]] = record

    def _ends_with_newline(self) -> bool:
        with self.path.open("rb") as fh:
            fh.seek(-1, os.SEEK_END)
            return fh.read(1) == b"\n"
