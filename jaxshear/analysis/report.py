"""Numbers with their errors, and verdicts: the words a finding may end in, a finding as one
structure (so that a summary and the table below it are written from the same object), and
the findings block that opens a result document."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUPPORTED = "supported"
NOT_SUPPORTED = "not supported"
CANNOT_DECIDE = "cannot be decided from these data"
VERDICTS = (SUPPORTED, NOT_SUPPORTED, CANNOT_DECIDE)

MAX_FINDINGS = 10  # a findings block is at most this many lines


def fmt(value, error=None, digits: int = 3, syst=None) -> str:
    """``value +- error`` (``value +- stat +- syst`` with a systematic error) with
    ``digits`` significant digits for the value and two for the errors; "n/a" for a
    value that is None or not finite; the value alone when the error is None or not
    finite."""
    if value is None or not np.isfinite(value):
        return "n/a"
    text = f"{value:.{digits}g}"
    if error is not None and np.isfinite(error):
        text += f" +- {error:.2g}"
        if syst is not None and np.isfinite(syst):
            text += f" +- {syst:.2g}"
    return text


def z_score(a, b) -> float:
    """(a - b) in units of the combined standard error of two (value, error) pairs."""
    return float((a[0] - b[0]) / np.hypot(a[1], b[1]))


@dataclass(frozen=True)
class Finding:
    """One conclusion: what is claimed, the measured number (with its errors, as text)
    and the verdict, one of :data:`VERDICTS`; ``detail`` says what would decide it or
    what the error includes (optional, kept short)."""

    claim: str
    measured: str
    verdict: str
    detail: str = ""

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(
                f"Finding.verdict: {self.verdict!r} is not one of {', '.join(VERDICTS)}"
            )

    def sentence(self) -> str:
        """The finding as one line: claim, number and verdict (and its detail)."""
        text = f"{self.claim}: {self.measured}. **{self.verdict.capitalize()}**"
        return text + (f" ({self.detail})." if self.detail else ".")


def findings_block(findings, title: str = "Findings") -> str:
    """The block that opens a machine-written document: a heading and one numbered line
    per finding (at most :data:`MAX_FINDINGS`), each written by :meth:`Finding.sentence`."""
    findings = list(findings)
    if not 0 < len(findings) <= MAX_FINDINGS:
        raise ValueError(
            f"findings: {len(findings)} findings; a findings block holds 1 to {MAX_FINDINGS}"
        )
    lines = [f"## {title}", ""]
    lines += [f"{i}. {f.sentence()}" for i, f in enumerate(findings, 1)]
    return "\n".join(lines) + "\n"
