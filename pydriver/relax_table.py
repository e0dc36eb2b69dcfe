"""The per-load-step table that `peri/unsat/relax` prints, read line by line.

The command prints a header line (`step suction Sr*s ...`), then one row per
load step, each row ten numbers (the last, `sub`, the accepted sub-steps of
an adaptive step) and an optional flag in parentheses:

    (not converged: <reason>)       no equilibrium at this step; no bond broken there
    (capped: bonds still breaking)  the pass or evaluation cap ended the step

Warnings, progress notes and `every` commands may print between rows; the
table ends with the summary line `peri/unsat/relax: N load steps, ...`.
This is the only reader of that table (runner, sweeps and tests use it).
"""

from __future__ import annotations

import re

# the columns as the command declares them (TABLE in lammps_plugin/peri_unsat_relax.cpp):
# (printed name, name here, integer?), in order; the header must be exactly these
TABLE = (("step", "step", True), ("suction", "suction", False), ("Sr*s", "sigma", False),
         ("passes", "passes", True), ("broken", "broken", True), ("total", "total", True),
         ("fnorm", "fnorm", False), ("iters", "iters", True), ("fevals", "fevals", True),
         ("sub", "sub", True))
COLUMNS = tuple(name for _, name, _ in TABLE)
INT_COLUMNS = tuple(name for _, name, is_int in TABLE if is_int)
HEADER = [printed for printed, _, _ in TABLE]
# the column names of steps.csv: with their units (LAMMPS units micro: kPa, nN)
CSV_NAMES = {"suction": "suction_kPa", "sigma": "sigma_kPa", "fnorm": "fnorm_nN"}
_SUMMARY = re.compile(r"^peri/unsat/relax: \d+ load steps")
_STOPPED = re.compile(r"^peri/unsat/relax: stopped at load step (\d+):")


class TableError(ValueError):
    """The output does not hold the table this reader declares."""


def stopped_at(line: str) -> int | None:
    """The load step of the line `peri/unsat/relax: stopped at load step K: ...`, or None."""
    m = _STOPPED.match(line)
    return int(m.group(1)) if m else None
_FLAG = re.compile(r"\((not converged|capped)(?::\s*([^)]*))?\)")


def parse_row(line: str) -> dict | None:
    """One table row as a dict, or None if the line is not a row."""
    words = line.split()
    n = len(COLUMNS)
    if len(words) < n:
        return None
    try:
        vals = [float(w) for w in words[:n]]
    except ValueError:
        return None
    row = dict(zip(COLUMNS, vals))
    for k in INT_COLUMNS:
        row[k] = int(row[k])
    m = _FLAG.search(line)
    row["converged"] = not (m and m.group(1) == "not converged")
    row["capped"] = bool(m and m.group(1) == "capped")
    row["reason"] = (m.group(2) or "").strip() if m and m.group(1) == "not converged" else ""
    return row


class TableReader:
    """Feed lines one at a time (`feed`); rows found so far are in `rows`."""

    def __init__(self, source: str = "the output"):
        self.rows: list[dict] = []
        self.inside = False
        self.stopped_early = False
        self.source = source

    def feed(self, line: str) -> dict | None:
        """Returns the row the line holds, if any; a TableError if the line is a
        table header other than the declared one."""
        words = line.split()
        if words == HEADER:
            self.inside = True
            return None
        if words[:2] == HEADER[:2] and not self.inside:
            raise TableError(f"{self.source}: the relax table's header {' '.join(words)!r} is "
                             f"not the one this driver reads ({' '.join(HEADER)!r}); the plugin "
                             "and the driver are of different versions: rebuild (make build)")
        if not self.inside:
            return None
        if not self.inside:
            return None
        if _SUMMARY.match(line):
            self.inside = False
            return None
        row = parse_row(line)
        if row is not None:
            self.rows.append(row)
        return row


def read(text: str, source: str = "the output") -> list[dict]:
    """All rows of every relax table in a text (screen output or log file)."""
    reader = TableReader(source)
    for line in text.splitlines():
        reader.feed(line)
    return reader.rows
