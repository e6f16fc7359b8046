"""Where a command's output file goes and in what format (`export -o`, `table -o`).

    --format given   -o FILE.SUFFIX                 the format; a known suffix must agree
    --format absent  -o FILE.SUFFIX                 the suffix's format (.csv, .json, ...)
    --format absent  -o FILE (unknown suffix)       SpecError at `-o`: say --format
    either           -o DIR (an existing folder)    DIR/NAME.FORMAT (format: given, else
                                                    the default)
    either           no -o                          None: the command's default place

A known suffix is `.FORMAT` of one of the command's formats (case-insensitive); with
--format, a file of an unknown suffix (plan.txt) is written as asked.
"""

from __future__ import annotations

from pathlib import Path

from motionuq.errors import SpecError

__all__ = ["output_target"]


def output_target(
    out: Path | None, fmt: str | None, formats: tuple[str, ...], name: str
) -> tuple[Path | None, str]:
    """(the file to write, or None for the default place; its format) of `-o out` and
    `--format fmt` (None: not given) among `formats` (the first is the default); `name`:
    the file's stem inside a folder given as `-o`. SpecError (key path `--format` or `-o`)
    for an unknown format, a suffix that contradicts --format, or an unknown suffix
    without it (module docstring)."""
    valid = ", ".join(formats)
    if fmt is not None and fmt not in formats:
        raise SpecError(f"unknown format {fmt!r}; valid: {valid}", key_path="--format")
    if out is None:
        return None, fmt or formats[0]
    out = Path(out)
    if out.is_dir():
        chosen = fmt or formats[0]
        return out / f"{name}.{chosen}", chosen
    suffix = out.suffix.lower().removeprefix(".")
    if suffix in formats:
        if fmt is not None and fmt != suffix:
            raise SpecError(
                f"--format {fmt} contradicts -o {out}, whose suffix says {suffix}; give "
                "one or make them agree",
                key_path="--format",
            )
        return out, suffix
    if fmt is None:
        raise SpecError(
            f"{out}: the suffix {out.suffix or '(none)'!r} names no format; use one of "
            f"{', '.join('.' + f for f in formats)} or give --format ({valid})",
            key_path="-o",
        )
    return out, fmt
