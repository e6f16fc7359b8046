"""`motionuq table`: one row per result file or sweep point of a study (`motionuq.output.table`).

Folders are searched for result files (``*.h5``, ``*.hdf5``, recursively, hidden files
left out); files are taken as given. A file that is not a readable motionuq result (any
other HDF5 file, a file of another result format version, a damaged one) is skipped and
named in `TableOutput.skipped` with the reason, which the CLI prints on stderr; no row at
all is an error.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from motionuq.commands.target import output_target
from motionuq.errors import ResultFileError, SpecError
from motionuq.output import hdf5
from motionuq.output.table import TABLE_FORMATS, TableRow, record_rows, table_text, write_table

RESULT_SUFFIXES = (".h5", ".hdf5")


@dataclass
class TableOutput:
    """The rows, the files skipped (path, reason) and where the table went (None: text)."""

    rows: list[TableRow]
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    path: Path | None = None
    text: str = ""


def result_files(sources: Iterable[Path]) -> list[Path]:
    """The files to read: every given file, and the result files under every given folder
    (sorted); SpecError for a source that does not exist."""
    files: list[Path] = []
    for source in sources:
        source = Path(source)
        if source.is_dir():
            found = (p for p in source.rglob("*") if p.suffix.lower() in RESULT_SUFFIXES)
            files.extend(sorted(p for p in found if p.is_file() and not p.name.startswith(".")))
        elif source.exists():
            files.append(source)
        else:
            raise SpecError("no such file or folder", file=str(source))
    return files


TABLE_NAME = "table"  # the file's stem when `-o` is a folder: FOLDER/table.FMT


def table(
    sources: Iterable[Path], fmt: str | None = None, out: Path | None = None
) -> TableOutput:
    """The study table of the sources (module docstring) as `fmt` (csv, json; None:
    `out`'s suffix, else csv), written to `out` when given (a folder: FOLDER/table.FMT;
    `motionuq.commands.target`), else returned as text."""
    out, fmt = output_target(out, fmt, TABLE_FORMATS, TABLE_NAME)
    sources = list(sources)
    output = TableOutput(rows=[])
    for path in result_files(sources):
        try:
            record = hdf5.read_any(path)
        except ResultFileError as error:
            output.skipped.append((path, str(error)))
            continue
        output.rows.extend(record_rows(record, path))
    if not output.rows:
        raise SpecError(
            "no result file among " + ", ".join(str(s) for s in sources)
            + (f" ({len(output.skipped)} skipped: {output.skipped[0][1]})" if output.skipped
               else "")
        )  # fmt: skip
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        output.path = write_table(out, output.rows, fmt)
    else:
        output.text = table_text(output.rows, fmt)
    return output
