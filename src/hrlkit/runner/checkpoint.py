"""One task's checkpoint: an ``.npz`` payload plus a JSON sidecar that vouches for it.

``save(state)`` stores NumPy arrays as arrays and every other value (numbers, strings, lists,
dicts, e.g. a Generator's ``bit_generator.state``) as one JSON document inside the same ``.npz``,
so the payload's SHA-256 covers all of it. The sidecar names the task, a hash of the run (the
experiment, its resolved config, the run seed and its input files) and the payload's digest and
file name.

A save writes a new payload file, then replaces the sidecar (the commit point), then removes the
old payload: a crash at any moment leaves the previous checkpoint or the new one, both valid.
``load()`` returns None when there is no checkpoint, and raises
:class:`~hrlkit.errors.CheckpointError` for a corrupt, truncated or foreign one: it never reuses
state it cannot vouch for. Payloads are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from hrlkit.errors import CheckpointError
from hrlkit.experiments.base import Scalars
from hrlkit.runner.progress import PROGRESS_SUFFIX
from hrlkit.runner.safeio import dumps_json, write_bytes, write_json

CHECKPOINT_FORMAT = "hrlkit-checkpoint/1"
_JSON_KEY = "__json__"


class TaskCheckpoint:
    """A :class:`~hrlkit.experiments.base.Checkpoint` for one task of one run."""

    def __init__(
        self,
        base: Path,
        task_id: str,
        run_hash: str,
        root: Path | None = None,
        scalars: Scalars | None = None,
    ) -> None:
        """``base``: the checkpoint's path without suffix, inside the run directory ``root``
        (written without following links below it; default: ``base``'s directory);
        ``scalars``: where the task reports its learning curve (``--tensorboard``), or None."""
        self.scalars = scalars
        self.base = Path(base)
        self.root = Path(root) if root is not None else self.base.parent
        self.task_id = task_id
        self.run_hash = run_hash
        self.sidecar = self.base.with_name(self.base.name + ".json")
        self.progress_file = self.base.with_name(self.base.name + PROGRESS_SUFFIX)
        self._last_progress = -float("inf")

    def progress(self, done: int, total: int, interval: float = 0.5) -> None:
        """Note that ``done`` of ``total`` units are finished (at most every ``interval`` s)."""
        now = time.monotonic()
        if now - self._last_progress >= interval or done >= total:
            self._last_progress = now
            write_json(self.progress_file, {"done": done, "total": total}, root=self.root)

    def save(self, state: dict[str, Any]) -> None:
        """Store ``state`` (string keys; arrays, or JSON-serialisable values)."""
        arrays = {k: v for k, v in state.items() if isinstance(v, np.ndarray)}
        if any(a.dtype == object for a in arrays.values()) or _JSON_KEY in state:
            raise ValueError(
                "checkpoint state: object arrays and the key '__json__' are not allowed"
            )
        others = {k: v for k, v in state.items() if k not in arrays}
        try:
            text = dumps_json(others)
        except ValueError as exc:
            raise ValueError(f"checkpoint state: {exc} (or store it in a NumPy array)") from None
        buffer = io.BytesIO()
        np.savez(buffer, allow_pickle=False, **arrays, **{_JSON_KEY: np.array(text)})
        payload = buffer.getvalue()
        digest = hashlib.sha256(payload).hexdigest()
        previous = self._read_sidecar(missing_ok=True, strict=False)
        payload_name = f"{self.base.name}.{digest[:16]}.npz"
        write_bytes(self.base.with_name(payload_name), payload, root=self.root)
        sidecar = {
            "format": CHECKPOINT_FORMAT,
            "task_id": self.task_id,
            "run_hash": self.run_hash,
            "payload": payload_name,
            "payload_sha256": digest,
            "payload_bytes": len(payload),
        }
        write_json(self.sidecar, sidecar, root=self.root)
        if previous and previous.get("payload") not in (None, payload_name):
            self.base.with_name(str(previous["payload"])).unlink(missing_ok=True)

    def load(self) -> dict[str, Any] | None:
        """The last saved state, or None if the task has not checkpointed yet."""
        sidecar = self._read_sidecar(missing_ok=True)
        if sidecar is None:
            return None
        where = f"checkpoint of task {self.task_id} ({self.sidecar})"
        fix = f"delete {self.sidecar} to restart the task from scratch"
        if sidecar.get("task_id") != self.task_id:
            raise CheckpointError(f"{where} belongs to task {sidecar.get('task_id')!r}; {fix}")
        if sidecar.get("run_hash") != self.run_hash:
            raise CheckpointError(
                f"{where} was written by a run with another config or seed; {fix}"
            )
        payload_name = sidecar.get("payload")
        if not isinstance(payload_name, str) or Path(payload_name).name != payload_name:
            raise CheckpointError(f"{where} names no valid payload file; {fix}")
        try:
            payload = self.base.with_name(payload_name).read_bytes()
        except OSError:
            raise CheckpointError(f"{where}: payload {payload_name} is missing; {fix}") from None
        if hashlib.sha256(payload).hexdigest() != sidecar.get("payload_sha256"):
            raise CheckpointError(f"{where} is corrupt or truncated (SHA-256 mismatch); {fix}")
        try:
            with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
                state = {k: npz[k] for k in npz.files if k != _JSON_KEY}
                state.update(json.loads(str(npz[_JSON_KEY])))
        except (ValueError, KeyError, OSError) as exc:
            raise CheckpointError(f"{where} cannot be read ({exc}); {fix}") from None
        return state

    def remove(self) -> None:
        """Delete the checkpoint (the task has finished and its result is saved)."""
        sidecar = self._read_sidecar(missing_ok=True, strict=False)
        self.sidecar.unlink(missing_ok=True)
        self.progress_file.unlink(missing_ok=True)
        if sidecar and isinstance(sidecar.get("payload"), str):
            self.base.with_name(Path(sidecar["payload"]).name).unlink(missing_ok=True)

    def _read_sidecar(self, missing_ok: bool, strict: bool = True) -> dict[str, Any] | None:
        try:
            text = self.sidecar.read_text(encoding="utf-8")
        except FileNotFoundError:
            if missing_ok:
                return None
            raise
        try:
            sidecar = json.loads(text)
            if not isinstance(sidecar, dict) or sidecar.get("format") != CHECKPOINT_FORMAT:
                raise ValueError("not a checkpoint sidecar")
        except ValueError:
            if not strict:
                return None
            raise CheckpointError(
                f"checkpoint sidecar {self.sidecar} is corrupt; delete it to restart "
                f"task {self.task_id} from scratch"
            ) from None
        return sidecar
