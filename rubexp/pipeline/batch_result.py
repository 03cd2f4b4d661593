"""What a batch reports: one :class:`RunOutcome` per run and the :class:`BatchResult` table."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

from rubexp._messages import collapse

__all__ = ["RunStatus", "RunOutcome", "BatchResult", "outcome_from_result"]

RunStatus = Literal["processed", "skipped", "failed"]
_STATUSES: tuple[str, ...] = ("processed", "skipped", "failed")
_SIGNALS = {"SIGINT": 2, "SIGHUP": 1, "SIGTERM": 15}


@dataclass(frozen=True)
class RunOutcome:
    """The small summary of one run in a batch (what a worker sends back).

    Attributes
    ----------
    run : str
        The run's name: its path relative to the batch root (POSIX separators).
    run_dir : str
        The run directory.
    out_dir : str or None
        Where its results were written (None when processing never started).
    status : {"processed", "skipped", "failed"}
        Processed now, skipped because up to date, or failed as a whole.
    reason : str
        Why it was skipped or failed, or a note from processing; empty when there is none.
    n_records, n_failed : int
        Records in the run, and records that could not be processed.
    failures : tuple of (str, str)
        ``(file, message)`` for each failed record.
    warnings : tuple of (str, str)
        ``(source, message)``: what the run's processing warned about.
    results_csv : str or None
        The run's ``results.csv``.
    input_hash, settings_hash : str
        Fingerprint of the inputs and the settings (from the provenance).
    elapsed_s : float
        Wall time spent on the run in its worker.
    """

    run: str
    run_dir: str
    out_dir: str | None
    status: RunStatus
    reason: str = ""
    n_records: int = 0
    n_failed: int = 0
    failures: tuple[tuple[str, str], ...] = ()
    results_csv: str | None = None
    input_hash: str = ""
    warnings: tuple[tuple[str, str], ...] = ()
    settings_hash: str = ""
    elapsed_s: float = 0.0

    def __post_init__(self) -> None:
        if self.status not in _STATUSES:
            raise ValueError(f"RunOutcome.status: invalid value {self.status!r}")

    def comparable(self) -> tuple[Any, ...]:
        """Everything but the timing, to compare the same batch on two executors."""
        return (self.run, self.status, self.reason, self.n_records, self.n_failed,
                self.failures, self.input_hash, self.settings_hash)


def outcome_from_result(run: str, run_dir: str, result: Any, elapsed_s: float) -> RunOutcome:
    """A :class:`RunOutcome` from a ``RunResult`` (or any object with the same attributes)."""
    status = getattr(result, "status", "processed")
    failures = tuple((str(f), str(m)) for f, m in getattr(result, "failures", ()) or ())
    out_dir = getattr(result, "out_dir", None)
    csv = getattr(result, "results_csv", None)
    return RunOutcome(
        run=run, run_dir=run_dir, out_dir=None if out_dir is None else str(out_dir),
        status=cast(RunStatus, status if status in _STATUSES else "failed"),
        reason=str(getattr(result, "message", "") or ""),
        n_records=int(getattr(result, "n_records", 0) or 0),
        n_failed=int(getattr(result, "n_failed", len(failures)) or 0),
        failures=failures,
        results_csv=None if csv is None else str(csv),
        input_hash=str(getattr(result, "input_hash", "") or ""),
        settings_hash=str(getattr(result, "settings_hash", "") or ""),
        elapsed_s=float(getattr(result, "elapsed_s", elapsed_s) or elapsed_s),
        warnings=tuple((str(f), str(m)) for f, m in getattr(result, "warnings", ()) or ()),
    )


@dataclass(frozen=True)
class BatchResult:
    """The outcome of a batch: one :class:`RunOutcome` per run, in run order.

    Attributes
    ----------
    root : str
        The batch root (run names are relative to it).
    outcomes : tuple of RunOutcome
        One per run, sorted by run name.
    campaign_csv : str or None
        The campaign table written (None when no run has results).
    executor : str
        Description of the executor used.
    elapsed_s : float
        Wall time of the whole batch.
    interrupted : bool
        True when the batch was interrupted; runs not finished are absent from ``outcomes``.
    notes : tuple of str
        Anything else worth telling (e.g. an unreadable results table left out of the campaign).
    n_runs : int
        Runs the batch was asked to process (0: as many as ``outcomes``).
    interrupted_by : str
        The signal that interrupted it (``"SIGINT"``, ``"SIGTERM"``), empty when it ran through.
    campaign_error : str
        Why the campaign table could not be written (no space, read-only), empty when it was.
    """

    root: str
    outcomes: tuple[RunOutcome, ...]
    campaign_csv: str | None
    executor: str
    elapsed_s: float
    interrupted: bool = False
    notes: tuple[str, ...] = field(default=())
    n_runs: int = 0
    interrupted_by: str = ""
    campaign_error: str = ""

    def by_status(self, status: RunStatus) -> tuple[RunOutcome, ...]:
        """The outcomes with one status."""
        return tuple(o for o in self.outcomes if o.status == status)

    @property
    def processed(self) -> tuple[RunOutcome, ...]:
        """Runs processed now."""
        return self.by_status("processed")

    @property
    def skipped(self) -> tuple[RunOutcome, ...]:
        """Runs skipped because their results were up to date."""
        return self.by_status("skipped")

    @property
    def failed(self) -> tuple[RunOutcome, ...]:
        """Runs that failed as a whole."""
        return self.by_status("failed")

    @property
    def n_failed_records(self) -> int:
        """Records that failed inside runs that were processed."""
        return sum(o.n_failed for o in self.outcomes if o.status != "failed")

    @property
    def exit_code(self) -> int:
        """0 when everything went through; 1 when a run or a record failed, or the campaign
        table could not be written; 128 + the signal number when interrupted (130 for
        SIGINT, 143 for SIGTERM, as a shell reports a process ended by that signal)."""
        if self.interrupted:
            return 128 + _SIGNALS.get(self.interrupted_by or "SIGINT", 2)
        return 1 if (self.failed or self.n_failed_records or self.campaign_error) else 0

    def summary_line(self) -> str:
        """One line: counts, executor, wall time."""
        text = (f"{len(self.outcomes)} runs: {len(self.processed)} processed, "
                f"{len(self.skipped)} skipped, {len(self.failed)} failed")
        if self.n_failed_records:
            text += f" ({self.n_failed_records} records failed)"
        n_warn = sum(len(o.warnings) for o in self.outcomes)
        if n_warn:
            text += f", {n_warn} warning(s)"
        text += f" on {self.executor} in {self.elapsed_s:.1f} s"
        if self.interrupted:
            total = max(self.n_runs, len(self.outcomes))
            text += (f"; INTERRUPTED by {self.interrupted_by or 'SIGINT'} after "
                     f"{len(self.outcomes)} of {total} runs (the others were stopped and left "
                     "as they were; rerun to resume)")
        return text

    def table(self) -> str:
        """The closing table: every run with its status and reason, failed records below it."""
        headers = ("run", "status", "records", "failed", "time_s", "reason")
        rows = [(o.run or ".", o.status, str(o.n_records), str(o.n_failed), f"{o.elapsed_s:.2f}",
                 _one_line(o.reason)) for o in self.outcomes]
        widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers[:-1])]
        right = {2, 3, 4}

        def fmt(cells: tuple[str, ...]) -> str:
            parts = [c.rjust(w) if i in right else c.ljust(w)
                     for i, (c, w) in enumerate(zip(cells[:-1], widths, strict=True))]
            return "  ".join(parts + [cells[-1]]).rstrip()

        lines = [fmt(headers), fmt(tuple("-" * len(h) for h in headers))]
        for o, row in zip(self.outcomes, rows, strict=True):
            lines.append(fmt(row))
            lines.extend(f"    {line}" for line in collapse(_relative(o.run_dir, o.failures)))
            lines.extend(f"    warning: {line}"
                         for line in collapse(_relative(o.run_dir, o.warnings)))
        lines.append("")
        lines.append(self.summary_line())
        lines.extend(self.notes)
        if self.campaign_error:
            lines.append(self.campaign_error)
        if self.campaign_csv is not None:
            lines.append(f"campaign table: {self.campaign_csv}")
        return "\n".join(lines)


def _relative(run_dir: str, items: Iterable[tuple[str, str]]) -> list[tuple[str, str]]:
    """``(file, message)`` with the file relative to its run (none for the run itself) and
    not repeated in the message, for :func:`rubexp._messages.collapse`: whole messages,
    never cut."""
    out = []
    for file, message in items:
        lines = [ln.removeprefix(f"{file}: ") for ln in str(message).splitlines()]
        try:
            rel = Path(file).relative_to(run_dir).as_posix()
        except ValueError:
            rel = file
        out.append(("" if rel in (".", "") else rel, "\n".join(
            f"{rel}: {ln}" if rel not in (".", "") else ln for ln in lines)))
    return out


def _one_line(text: str, limit: int = 160) -> str:
    flat = " ".join(text.split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."
