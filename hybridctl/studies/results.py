"""A study's output folder: its results table, written as trials finish, and what resumes it.

Layout of ``OUT/``::

    study.json           the study as run (its description, fingerprint, base scenario)
    parts/part-*.parquet rows of finished trials, one file per flushed batch (each written to a
                         temporary name, then renamed: a part is whole or absent)
    trials.parquet       every row in one table (rewritten, atomically, when a run ends or is
                         interrupted; :meth:`ResultStore.table` reads the parts)
    logs/<trial_id>/     result.npz and metadata.json of each trial (``keep_logs``), readable by
                         :meth:`hybridctl.SimulationResult.load` and ``hybridctl replay``
    report.md, figures/  the summary (:mod:`hybridctl.studies.summary`)

A process killed mid-study loses only the rows it had not flushed; resuming reads the parts,
skips the trials whose identity is there, and never writes a row twice. A tuning removes the
rows of candidates its storage does not hold as told (:meth:`ResultStore.discard`), one part
rewritten atomically at a time.
"""

from __future__ import annotations

import json
import logging
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from hybridctl.results.atomic_files import replacing
from hybridctl.studies.exceptions import StudyError
from hybridctl.studies.keys import BaseScenario
from hybridctl.studies.spec import Study

__all__ = ["ResultStore", "load_results"]

logger = logging.getLogger(__name__)


def _frame(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    return pd.DataFrame.from_records(list(rows))


class ResultStore:
    """The output folder of one study (see the module's docstring for its layout)."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.parts = self.out / "parts"
        self.logs = self.out / "logs"
        self.table_path = self.out / "trials.parquet"
        self.manifest = self.out / "study.json"

    def open(
        self, study: Study, base: BaseScenario, resume: bool, t_from: float | None = None
    ) -> None:
        """Create the folder, or check that it holds this study when resuming.

        Raises:
            StudyError: the folder holds results and ``resume`` is false; or it holds another
                study's (or the same study's with other settings) and ``resume`` is true.
        """
        fingerprint = study.fingerprint(base)
        existing = self.manifest.is_file() or bool(self.part_files())
        if existing:
            written = self._read_manifest()
            name = written.get("study", {}).get("name", "?")
            if not resume:
                raise StudyError(
                    f"{self.out} already holds results of study '{name}' "
                    f"({len(self.part_files())} parts): pass --resume to continue it, or "
                    "choose another --out"
                )
            if written.get("fingerprint") != fingerprint:
                raise StudyError(
                    f"{self.out} holds study '{name}' with other settings (fingerprint "
                    f"{written.get('fingerprint')}, this one {fingerprint}): resume only the "
                    "same study, or choose another --out"
                )
            return
        try:
            self.parts.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise StudyError(f"cannot create the output folder {self.out}: {error}") from None
        manifest = {
            "study": study.describe(),
            "fingerprint": fingerprint,
            "scenario": base.identity(),
            "t_from": t_from,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        with replacing(self.manifest) as temporary:
            temporary.write_text(json.dumps(manifest, indent=2, default=str), encoding="utf-8")

    def describe_claims(self, claims: dict[str, dict[str, str]]) -> None:
        """Add the claims' names (column → name, claim, unit) to ``study.json``."""
        manifest = self._read_manifest()
        known = manifest.setdefault("claims", {})
        if all(column in known for column in claims):
            return
        known.update(claims)
        with replacing(self.manifest) as temporary:
            temporary.write_text(json.dumps(manifest, indent=2, default=str), encoding="utf-8")

    def claims(self) -> dict[str, dict[str, str]]:
        """The claims' columns → their names, what they claim and their units."""
        return dict(self._read_manifest().get("claims", {}))

    def _read_manifest(self) -> dict[str, Any]:
        if not self.manifest.is_file():
            return {}
        try:
            value = json.loads(self.manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise StudyError(f"{self.manifest} cannot be read: {error}") from None
        return value if isinstance(value, dict) else {}

    def part_files(self) -> list[Path]:
        """The finished batches, oldest first."""
        if not self.parts.is_dir():
            return []
        return sorted(self.parts.glob("part-*.parquet"))

    def append(self, rows: Sequence[dict[str, Any]]) -> Path | None:
        """Write a batch of rows as a new part (atomically); None for no rows."""
        if not rows:
            return None
        self.parts.mkdir(parents=True, exist_ok=True)
        name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        path = self.parts / name
        with replacing(path) as temporary:
            _frame(rows).to_parquet(temporary, index=False, engine="pyarrow")
        return path

    def discard(self, trial_ids: set[str]) -> int:
        """Remove the rows of ``trial_ids`` from the parts; the number of rows removed.

        Each part that holds one is rewritten without it (atomically, under its own name) or
        removed when nothing is left of it, so that a process killed meanwhile leaves every
        part whole: the old or the new one.

        Raises:
            StudyError: a part cannot be read.
        """
        removed = 0
        for path in self.part_files():
            frame = self._read_part(path)
            drop = frame["trial_id"].isin(trial_ids) if "trial_id" in frame else None
            if drop is None or not drop.any():
                continue
            removed += int(drop.sum())
            if drop.all():
                path.unlink(missing_ok=True)
                continue
            with replacing(path) as temporary:
                frame[~drop].to_parquet(temporary, index=False, engine="pyarrow")
        return removed

    def write_log(self, trial_id: str, log: bytes, metadata: str) -> Path:
        """Write a trial's ``result.npz`` and ``metadata.json`` (the format of
        :meth:`hybridctl.SimulationResult.save`)."""
        folder = self.logs / trial_id
        folder.mkdir(parents=True, exist_ok=True)
        with replacing(folder / "result.npz") as temporary:
            temporary.write_bytes(log)
        with replacing(folder / "metadata.json") as temporary:
            temporary.write_bytes(metadata.encode())
        return folder

    def table(self) -> pd.DataFrame:
        """Every row written so far, one per trial, in the study's order.

        Raises:
            StudyError: a part cannot be read.
        """
        frames = [self._read_part(path) for path in self.part_files()]
        frames = [frame for frame in frames if len(frame)]
        if not frames:
            return pd.DataFrame()
        table = pd.concat(frames, ignore_index=True, sort=False)
        duplicated = table["trial_id"].duplicated()
        if duplicated.any():
            logger.warning("%d duplicated trial rows left out", int(duplicated.sum()))
            table = table[~duplicated]
        return table.sort_values("position", kind="stable").reset_index(drop=True)

    @staticmethod
    def _read_part(path: Path) -> pd.DataFrame:
        try:
            return pd.read_parquet(path, engine="pyarrow")
        except Exception as error:  # pyarrow's errors: all mean "corrupt"
            raise StudyError(
                f"{path} cannot be read ({type(error).__name__}: {error}); remove it and "
                "resume to run its trials again"
            ) from None

    def finished(self) -> set[str]:
        """The identities of the trials with a row."""
        table = self.table()
        return set(table["trial_id"]) if len(table) else set()

    def consolidate(self) -> Path | None:
        """Rewrite ``trials.parquet`` from the parts (atomically); None when there is no row."""
        table = self.table()
        if not len(table):
            return None
        with replacing(self.table_path) as temporary:
            table.to_parquet(temporary, index=False, engine="pyarrow")
        return self.table_path


def load_results(out: str | Path) -> pd.DataFrame:
    """The results table of a study's output folder (read from its parts, so that it holds
    every finished trial even when the run was killed).

    Raises:
        StudyError: the folder holds no study.
    """
    store = ResultStore(out)
    if not store.manifest.is_file() and not store.part_files():
        raise StudyError(f"{out} holds no study results (no study.json, no parts/)")
    return store.table()
