"""Checkpoints of long DEM runs: the whole loop state, written atomically (temporary file, then
rename) every N macro steps, with a fingerprint of the run's inputs so that a resume never mixes
two different runs. In a distributed run every rank writes its own file (its samples) and a
resume happens only if every rank finds its file at the same macro step."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
from pathlib import Path

log = logging.getLogger(__name__)


def fingerprint(*parts) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


class Checkpointer:
    """save(step, state) every `every` steps; load() the last one if its fingerprint matches."""

    def __init__(self, path, every: int, key: str, resume: bool = True, comm=None):
        from msdem.dem.parallel import SerialComm

        self.comm = comm or SerialComm()
        path = Path(path)
        if self.comm.size > 1:  # checkpoint.pkl -> checkpoint.rank1of2.pkl
            path = path.with_name(f"{path.stem}.rank{self.comm.rank}of{self.comm.size}{path.suffix}")
        self.path = path
        self.every = int(every)
        self.key = key
        self.resume = resume

    def due(self, step: int) -> bool:
        return self.every > 0 and step > 0 and step % self.every == 0

    def save(self, state: dict) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        with open(tmp, "wb") as fh:
            pickle.dump({"key": self.key, "state": state}, fh, protocol=pickle.HIGHEST_PROTOCOL)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def load(self):
        state = self._load_local()
        step = None if state is None else state.get("step")
        if self.comm.size > 1 and not (self.comm.agree(step) and step is not None):
            if step is not None:
                log.warning("%s: the other ranks' checkpoints are missing or at another step, starting afresh", self.path)
            return None
        return state

    def _load_local(self):
        if not (self.resume and self.path.exists()):
            return None
        try:
            with open(self.path, "rb") as fh:
                data = pickle.load(fh)
        except Exception as exc:  # a truncated file cannot happen (atomic rename) but say so if it does
            log.warning("%s: unreadable checkpoint (%s), starting afresh", self.path, exc)
            return None
        if data.get("key") != self.key:
            log.warning("%s: checkpoint belongs to another run (inputs changed), starting afresh", self.path)
            return None
        log.info("resuming from %s", self.path)
        return data["state"]

    def clear(self) -> None:
        if self.path.exists():
            self.path.unlink()
