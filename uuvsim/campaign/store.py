"""A campaign's folder: its definition, and each case's row written the moment it completes.

``campaign.json`` holds the campaign's fingerprint (a digest of every case's definition), the code
version and one entry per run of it (backend, workers, wall time, cases per minute).
``cases.jsonl`` gets one line per finished case, flushed to disk at once, so that an interrupted
or crashed campaign keeps every case it did, and ``--resume`` runs only the others. A case's logs
(``--keep-logs``) go to ``cases/NNNN/``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from uuvsim.campaign.backends import WORKER_FAILED
from uuvsim.campaign.cases import LOGS_KEY, Campaign, code_version
from uuvsim.errors import UserError

ROWS_NAME = "cases.jsonl"  #: one row per finished case, appended as each ends
INFO_NAME = "campaign.json"  #: the campaign's fingerprint, code version and runs


class CampaignStore:
    """The output folder of one campaign.

    Parameters
    ----------
    out : Path
        The folder; created if missing.
    campaign : Campaign
        The cases to run.
    resume : bool
        Continue the campaign already in ``out`` (it must be the same campaign); without it,
        ``out`` must not hold one, so that no result is overwritten.

    Raises
    ------
    UserError
        If ``out`` cannot be created or written, holds another campaign, or (without ``resume``)
        already holds this one.
    """

    def __init__(self, out: Path, campaign: Campaign, resume: bool = False):
        self.out = Path(out)
        self.rows_file = self.out / ROWS_NAME
        self.info_file = self.out / INFO_NAME
        self.fingerprint = campaign.fingerprint()
        self.total = len(campaign.cases)
        check_folder(self.out, resume)
        if resume:
            self.info = self._read_info()
            if self.info.get("fingerprint") != self.fingerprint:
                raise UserError(
                    f"{self.info_file}: fingerprint: expected the campaign given on the command "
                    "line; this folder holds another (other scenario, seeds, grid or overrides)"
                )
            _drop_partial_line(self.rows_file)
        else:
            self.info = {
                "fingerprint": self.fingerprint,
                "code": code_version(),
                "cases": self.total,
                "runs": [],
            }
            self._write_info()

    def done(self) -> dict[int, dict]:
        """The rows already stored, by case index (a worker's lost case counts as not done)."""
        rows: dict[int, dict] = {}
        if not self.rows_file.exists():
            return rows
        with open(self.rows_file, encoding="utf-8") as fh:
            for line in fh:
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # the line being written when the campaign stopped
                    continue
                if str(row.get("error", "")).startswith(WORKER_FAILED):
                    rows.pop(row["case"], None)
                else:
                    rows[row["case"]] = row
        return rows

    def append(self, row: dict) -> None:
        """Store one finished case at once (its logs, if any, into ``cases/NNNN/``)."""
        logs = row.pop(LOGS_KEY, None)
        if logs:
            folder = self.out / "cases" / f"{row['case']:04d}"
            folder.mkdir(parents=True, exist_ok=True)
            for name, content in logs.items():
                (folder / name).write_bytes(content)
        with open(self.rows_file, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(row, default=str) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def record_run(
        self,
        backend: str,
        workers: int | None,
        cases_run: int,
        wall_s: float,
        peak_rss_mb: float | None = None,
    ) -> dict:
        """Add this run's backend, pace and workers' peak memory to ``campaign.json``."""
        entry = {
            "backend": backend,
            "workers": workers,
            "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "cases_run": cases_run,
            "wall_s": round(wall_s, 3),
            "cases_per_minute": round(60 * cases_run / wall_s, 3) if wall_s > 0 else None,
            "worker_peak_rss_mb": None if peak_rss_mb is None else round(peak_rss_mb, 1),
        }
        self.info["runs"].append(entry)
        self._write_info()
        return entry

    def _read_info(self) -> dict:
        try:
            return json.loads(self.info_file.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise UserError(
                f"{self.info_file}: not found; --resume expects a campaign folder"
            ) from None
        except (OSError, json.JSONDecodeError) as err:
            raise UserError(f"{self.info_file}: expected a campaign's JSON: {err}") from None

    def _write_info(self) -> None:
        partial = self.info_file.with_suffix(".json.partial")
        partial.write_text(json.dumps(self.info, indent=1) + "\n", encoding="utf-8")
        partial.replace(self.info_file)


def _drop_partial_line(path: Path) -> None:
    """Cut the line a killed campaign was writing, so that the next row starts a line of its own."""
    if not path.exists():
        return
    content = path.read_bytes()
    if content and not content.endswith(b"\n"):
        path.write_bytes(content[: content.rfind(b"\n") + 1])


def check_folder(out: Path, resume: bool = False) -> None:
    """Before any work: ``out`` can be written, and holds a campaign if and only if ``resume``.

    Raises
    ------
    UserError
        If it cannot be created or written, holds a campaign that ``resume`` is not asked to
        finish (its results are never overwritten), or holds none to resume.
    """
    from uuvsim.commands import writable_folder

    if resume and not (Path(out) / INFO_NAME).exists():  # before creating anything
        raise UserError(f"--resume {out}: expected a campaign folder ({INFO_NAME} not found)")
    out = writable_folder(out)
    holds = (out / ROWS_NAME).exists() or (out / INFO_NAME).exists()
    if holds and not resume:
        raise UserError(
            f"{out}: already holds a campaign; finish it with --resume {out} or choose "
            "another --out"
        )
