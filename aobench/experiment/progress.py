"""The progress bar of a run on stderr (rich), or nothing."""

from __future__ import annotations


class Progress:
    """A rich progress bar (tasks done and left, ETA) on stderr, or nothing."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        if enabled and total:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
            from rich.progress import Progress as RichProgress

            self.bar = RichProgress(
                TextColumn("{task.description:<40}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self.bar.start()
            self.task = self.bar.add_task("planning", total=total)

    def describe(self, text: str) -> None:
        if self.bar:
            self.bar.update(self.task, description=text[:40])

    def advance(self, n: int = 1) -> None:
        if self.bar and n:
            self.bar.advance(self.task, n)

    def close(self) -> None:
        if self.bar:
            self.bar.update(self.task, description="done")
            self.bar.stop()
