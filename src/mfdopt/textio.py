"""Reading text input files: one decoder and one CSV splitter for every reader.

Every mfdopt reader (lab tests, buildings, matrices, layouts, ground-motion
records) takes its text through :func:`read_text`, so all of them accept the
same encodings and fail the same way:

* UTF-8, with or without a byte-order mark (Excel's "CSV UTF-8" writes one);
* UTF-16 with a byte-order mark, little or big endian (Excel's "Unicode
  text" writes UTF-16 LE with a BOM).

Anything else (Latin-1 text, random bytes, a zip file, UTF-16 without a BOM)
is one :class:`mfdopt.errors.InputError` line saying the file is not text in
a supported encoding, with the line and byte where decoding failed.

:func:`csv_rows` splits lines with the :mod:`csv` module and turns its
field-size error (a cell longer than :data:`MAX_FIELD` characters) into one
line naming the file and line.

:func:`sniff_dialect` recognises, once for every reader, the two CSV dialects
spreadsheets write: ``,`` separators with ``.`` decimals, and ``;``
separators (Excel in most of Europe), with ``,`` or ``.`` decimals. With
decimal commas, :func:`csv_rows` turns every cell that is a number written
with a decimal comma (``-1,25``, ``3,5E-03``) into its ``.`` form; other cells
are left as they are, so a thousands separator (``1.234,5``) still fails as
"not a number" in the reader.
"""

from __future__ import annotations

import codecs
import csv
import math
import os
import re
import stat as statmod
import tomllib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mfdopt.errors import InputError

__all__ = [
    "finite_number",
    "read_toml",
    "COMMA",
    "ENCODINGS_HELP",
    "MAX_BYTES",
    "MAX_FIELD",
    "CsvDialect",
    "csv_rows",
    "decode",
    "read_text",
    "sniff_dialect",
]

#: what a user is told the readers accept
ENCODINGS_HELP = "UTF-8 (with or without BOM) or UTF-16 with BOM"

#: largest input file [bytes]: 1 GiB. A lab test at 1024 Hz for an hour with
#: six columns of 20 characters is ~0.5 GB; anything bigger is not one of ours
#: and would only exhaust memory.
MAX_BYTES = 1 << 30

#: longest CSV cell [characters], the csv module's default limit (131072). No
#: number or column name is that long; a longer cell is a damaged file.
MAX_FIELD = csv.field_size_limit()

_BOMS = (
    (codecs.BOM_UTF8, "utf-8-sig", "UTF-8"),
    (codecs.BOM_UTF16_LE, "utf-16", "UTF-16"),
    (codecs.BOM_UTF16_BE, "utf-16", "UTF-16"),
)


def _line_of(raw: bytes, pos: int, width: int = 1) -> int:
    newline = "\n".encode("utf-16-le") if width == 2 else b"\n"
    return raw.count(newline, 0, pos) + 1


def decode(raw: bytes, where: str) -> str:
    """Text of a file's bytes in a supported encoding.

    Parameters
    ----------
    raw : bytes
        The file's content.
    where : str
        Name of the file, first word of the error message.

    Returns
    -------
    str
        The text, without the byte-order mark.

    Raises
    ------
    InputError
        The bytes are not UTF-8 or BOM-marked UTF-16 text, or hold a NUL
        character (a binary file).
    """
    enc, label = "utf-8", "UTF-8"
    for bom, codec, name in _BOMS:
        if raw.startswith(bom):
            enc, label = codec, name
            break
    nul = raw.find(b"\x00") if label != "UTF-16" else -1
    if nul >= 0:
        # every other byte NUL: UTF-16 that lost its byte-order mark
        half = raw[:2000]
        zeros = max(half[0::2].count(0), half[1::2].count(0))
        kind = (
            "UTF-16 text without a byte-order mark"
            if zeros >= 0.4 * len(half) else "binary file, not text"
        )
        raise InputError(
            f"{where}: {kind} (NUL byte at line {_line_of(raw, nul)}, byte "
            f"{nul}); save it as {ENCODINGS_HELP} text"
        )
    try:
        text = raw.decode(enc)
    except UnicodeDecodeError as exc:
        width = 2 if label == "UTF-16" else 1
        line = _line_of(raw, exc.start, width)
        raise InputError(
            f"{where}: not text in a supported encoding ({label} decoding fails at line "
            f"{line}, byte {exc.start}: 0x{raw[exc.start]:02x}); save it as {ENCODINGS_HELP}"
        ) from None
    if text.startswith("\ufeff"):  # the utf-16 codec leaves no BOM; utf-8 without sig might
        text = text[1:]
    nul = text.find("\x00")
    if nul >= 0:
        line = text.count("\n", 0, nul) + 1
        raise InputError(
            f"{where}: binary file, not text (NUL character at line {line}); "
            f"save it as {ENCODINGS_HELP} text"
        )
    return text


def read_text(path: str | os.PathLike, what: str = "file") -> str:
    """Read a text file in a supported encoding (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file is, for the messages ("CSV file", "TOML file", ...).

    Returns
    -------
    str
        The decoded text (BOM removed; line endings untouched).

    Raises
    ------
    InputError
        Missing or unreadable file, a directory, a file over :data:`MAX_BYTES`,
        or bytes that are not text in a supported encoding.
    """
    where = os.fspath(path)
    p = Path(where)
    too_big = (
        f"{where}: larger than the {MAX_BYTES >> 20} MiB an input {what} may have; "
        "split or decimate it"
    )
    try:
        st = p.stat()
        if statmod.S_ISDIR(st.st_mode):
            raise IsADirectoryError
        if statmod.S_ISCHR(st.st_mode) or statmod.S_ISBLK(st.st_mode):
            raise InputError(f"{where}: a device, not a {what}; give the file path")
        if st.st_size > MAX_BYTES:
            raise InputError(too_big)
        with open(p, "rb") as fh:  # bounded read: a pipe has no size to check first
            raw = fh.read(MAX_BYTES + 1)
        if len(raw) > MAX_BYTES:
            raise InputError(too_big)
    except FileNotFoundError:
        raise InputError(f"{where}: file not found; check the path") from None
    except IsADirectoryError:
        raise InputError(f"{where}: is a directory, not a {what}; give the file path") from None
    except OSError as exc:
        raise InputError(
            f"{where}: cannot read the {what} ({exc.strerror}); check the path and permissions"
        ) from None
    return decode(raw, where)


@dataclass(frozen=True)
class CsvDialect:
    """Separator and decimal mark of a CSV file.

    Attributes
    ----------
    delimiter : {",", ";"}
    decimal : {".", ","}
    """

    delimiter: str = ","
    decimal: str = "."

    def describe(self) -> str:
        """``"';' separators, ',' decimals"`` for messages."""
        return f"{self.delimiter!r} separators, {self.decimal!r} decimals"


#: the default dialect: comma separators, decimal point
COMMA = CsvDialect()

# a number written with a decimal comma (and no point): 1,5  -0,25  3,5E-03  ,5
_DECIMAL_COMMA = re.compile(r"[+-]?(?:\d+,\d*|,\d+)(?:[eE][+-]?\d+)?", re.ASCII)



def read_toml(path: str | os.PathLike, what: str = "TOML file") -> dict:
    """Read a TOML file through :func:`read_text`, with one-line errors.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is, for the messages (e.g. ``"design file"``).

    Returns
    -------
    dict
        The TOML document.

    Raises
    ------
    InputError
        Unreadable or undecodable file, a syntax error, an integer beyond
        Python's digit limit or nesting too deep: one line naming the file.
    """
    text = read_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc).splitlines()[0]
        raise InputError(f"{path}: TOML syntax error: {msg}; fix the file") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        msg = " ".join(str(exc).split())[:120]
        raise InputError(f"{path}: TOML value not readable ({msg}); fix the file") from None
    except RecursionError:
        raise InputError(f"{path}: TOML arrays or tables nested too deeply; fix the file") from None

def sniff_dialect(lines: Iterable[str], comments: str = "#", probe: int = 50) -> CsvDialect:
    """Dialect of a CSV file from its first lines.

    The separator is ``;`` when the first line that is not blank or a comment
    splits into more cells at ``;`` than at ``,``; otherwise ``,``. With
    ``;`` separators the decimal mark is ``,`` when any cell of the first
    ``probe`` lines is a number with a decimal comma.

    Parameters
    ----------
    lines : iterable of str
        Lines of the file (header and data).
    comments : str
        Characters that start a comment line.
    probe : int
        Lines looked at.

    Returns
    -------
    CsvDialect
    """
    first: str | None = None
    decimal = "."
    seen = 0
    for line in lines:
        s = line.strip()
        if not s or s[0] in comments:
            continue
        if first is None:
            first = s
            if s.count(";") <= s.count(","):
                return COMMA
        if any(_DECIMAL_COMMA.fullmatch(c.strip().strip('"')) for c in s.split(";")):
            decimal = ","
            break
        seen += 1
        if seen >= probe:
            break
    if first is None:
        return COMMA
    return CsvDialect(";", decimal)


def _point_decimals(cells: list[str]) -> list[str]:
    return [c.replace(",", ".") if _DECIMAL_COMMA.fullmatch(c.strip()) else c for c in cells]


def csv_rows(
    lines: Iterable[str],
    where: str,
    linenos: Iterable[int] | None = None,
    dialect: CsvDialect = COMMA,
) -> Iterator[list[str]]:
    """Split separated lines into cells with the :mod:`csv` module.

    Parameters
    ----------
    lines : iterable of str
        One record a line (no embedded newlines).
    where : str
        File name for the messages.
    linenos : iterable of int, optional
        1-based line number of each line in the file (default 1, 2, ...).
    dialect : CsvDialect, optional
        Separator and decimal mark (:func:`sniff_dialect`); default ``,`` and ``.``.

    Yields
    ------
    list of str
        The cells of each line; with decimal commas, numeric cells in ``.`` form.

    Raises
    ------
    InputError
        A cell longer than :data:`MAX_FIELD` characters, or a line the csv
        module cannot split.
    """
    numbers = iter(linenos) if linenos is not None else None
    for k, line in enumerate(lines, start=1):
        lineno = next(numbers, k) if numbers is not None else k
        try:
            # one reader per line: an unclosed quote must not swallow the following lines
            cells = next(csv.reader([line], delimiter=dialect.delimiter), [])
            yield _point_decimals(cells) if dialect.decimal == "," else cells
        except csv.Error as exc:
            if "field larger than field limit" in str(exc):
                raise InputError(
                    f"{where}: line {lineno}: a cell is longer than {MAX_FIELD} characters; "
                    "the file is damaged (no number or name is that long)"
                ) from None
            raise InputError(
                f"{where}: line {lineno}: cannot split the line into cells ({exc}); "
                "fix the quoting"
            ) from None


def finite_number(v: object) -> float | None:
    """``v`` as a float when it is a finite real number read from a file, else None.

    Booleans, strings, NaN, infinities and integers beyond the float range (TOML
    integers are unbounded, so ``math.isfinite`` would raise ``OverflowError``)
    all give None, for the caller's one-line error.
    """
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None
