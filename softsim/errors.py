"""The error types softsim shows its users.

Every problem with user input (a description, a scenario, a CSV, a command-line value) is raised
as a SoftsimError carrying where it is (file, line, column) and which field it concerns. The CLI
prints it as ``file:line:col: field.path: message`` and exits with code 2; the library never
prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Location:
    """A place in a user's file; line and column are 1-based, None where unknown."""

    file: str | Path | None = None
    line: int | None = None
    col: int | None = None

    def __str__(self) -> str:
        parts = [str(self.file) if self.file is not None else "<command line>"]
        if self.line is not None:
            parts.append(str(self.line))
            parts.append(str(self.col if self.col is not None else 1))
        return ":".join(parts)


class SoftsimError(Exception):
    """Bad input or an impossible request, reported as ``file:line:col: field.path: message``."""

    def __init__(self, message: str, location: Location | None = None, field_path: str = ""):
        super().__init__(message)
        self.message = message
        self.location = location or Location()
        self.field_path = field_path

    def __str__(self) -> str:
        head = str(self.location)
        if self.field_path:
            head = f"{head}: {self.field_path}"
        return f"{head}: {self.message}"


class MissingFile(SoftsimError):
    """A file an input names is not where it says (a results folder moved or copied without the
    files its scenario names, a description renamed): the report states it where it needs the
    file, rather than failing."""


class Diverged(Exception):
    """The simulation left the physical range; ``reason`` says how, when and where. Raised by
    the divergence guard (softsim.physics.guard); a batch records it as the trial's outcome, the
    CLI prints it for a single run (a bench), exit 2."""

    def __init__(self, reason: str, time_s: float, joint: str):
        self.reason = reason
        self.time_s = time_s
        self.joint = joint
        super().__init__(f"diverged: {self.detail}")

    @property
    def detail(self) -> str:
        """What, when and where, without the word "diverged" (a trial row's outcome says it)."""
        return f"{self.reason} at t={self.time_s:.4f} s, joint {self.joint}"
