"""CSV files as tables of named columns, parsed numerically (private).

The columns a layout asks for are read in one pass by :func:`numpy.loadtxt` (compiled, memory
bounded by the parsed arrays, not by the file's text). When that fails — a malformed value, a
short row, blank lines — the file is read again row by row with :mod:`csv`, which names the
line and the column of the problem; a correct file never takes that path.
"""

import codecs
import csv
import warnings
from pathlib import Path

import numpy as np

from ._columns import parse
from ._raw import fail

_HEAD_BYTES = 1 << 16
_CHUNK = 1 << 18
# Width of the text fields the fast path reads (booleans, a hand column of True / False); a
# longer field is cut, matches nothing, and sends the file to the exact path.
_TEXT_WIDTH = 8


def _text_values(text, kind):
    """Booleans or hand values from a column of short texts, vectorised; None if any is bad.

    Numbers go through ``float`` only after the texts that Python's ``float`` reads but a log
    never holds (``1_0``, non-ASCII digits) are ruled out.
    """
    low = np.char.lower(np.char.strip(text))
    if kind == "bool":
        true, false = np.isin(low, (b"true", b"1", b"1.0")), np.isin(low, (b"false", b"0", b"0.0"))
        return true if np.all(true | false) else None
    true, false = low == b"true", low == b"false"
    rest = text[~(true | false)]
    codes = rest.view(np.uint8)
    if rest.size and ((np.char.find(rest, b"_") >= 0).any() or codes.max() > 127):
        return None
    values = np.where(true, 1.0, 0.0)
    try:
        values[~(true | false)] = rest.astype(float)
    except ValueError:
        return None
    return values


def _binary_error(path, head, offset):
    return fail(
        path,
        f"not a text CSV file: byte {head[offset]:#04x} at offset {offset} is not text (a binary "
        "file, or a ROS bag without the .bag suffix?).",
    )


def _control_offset(text):
    """Offset of the first control character if the text has many (> 5 %), else None."""
    codes = np.frombuffer(text.encode("utf-32-le"), dtype=np.uint32)
    bad = ((codes < 32) & ~np.isin(codes, (9, 10, 13))) | (codes == 127)
    return int(np.argmax(bad)) if bad.sum() > 0.05 * max(codes.size, 1) else None


def _encoding(path, head):
    """The text encoding of a CSV file, told from its first bytes; binary files refused.

    UTF-8 (with or without a byte-order mark) and UTF-16 (with a mark, or told by its zero
    bytes) are read as such; other 8-bit text (Latin-1, Windows-1252) as Latin-1, under which
    the digits, signs and separators of a numeric log are the same bytes.
    """
    if head.startswith(codecs.BOM_UTF8):
        encoding = "utf-8-sig"
    elif head.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        encoding = "utf-16"
    elif len(head) >= 4 and head[1::2].count(0) > 0.4 * len(head) / 2 > head[::2].count(0):
        encoding = "utf-16-le"
    elif len(head) >= 4 and head[::2].count(0) > 0.4 * len(head) / 2 > head[1::2].count(0):
        encoding = "utf-16-be"
    else:
        try:
            codecs.getincrementaldecoder("utf-8")().decode(head, final=False)
            encoding = "utf-8"
        except UnicodeDecodeError:
            encoding = "latin-1"
    text = head.decode(encoding, errors="replace")
    offset = _control_offset(text)
    if offset is not None:
        raise _binary_error(path, head, min(len(text[:offset].encode(encoding)), len(head) - 1))
    return encoding


class CsvTable:
    """A CSV log: its encoding, header (first non-blank line) and data, read column-wise."""

    row_word = "line"

    def __init__(self, path):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file.")
        with open(path, "rb") as handle:
            head = handle.read(_HEAD_BYTES)
        self.path, self.source = path, str(path)
        self.encoding = _encoding(path, head)
        self.header, self.header_line, self.first_row = self._head()

    def _rows(self):
        """``(line number, fields)`` of every non-blank line, streamed."""
        try:
            with open(self.path, newline="", encoding=self.encoding) as handle:
                reader = csv.reader(handle)
                for row in reader:
                    if any(c.strip() for c in row):
                        yield reader.line_num, row
        except UnicodeDecodeError as exc:  # only UTF-8 can fail, past the sniffed head
            raise fail(
                self.path,
                f"not UTF-8 text: byte {exc.object[exc.start]:#04x} at offset {exc.start} of a "
                "later part of the file (the start reads as UTF-8); re-save it as UTF-8.",
            ) from None
        except csv.Error as exc:
            raise fail(self.path, f"line {reader.line_num} is not valid CSV ({exc}).") from None

    def _head(self):
        rows = self._rows()
        try:
            header_line, header = next(rows)
        except StopIteration:
            raise fail(self.path, "the file is empty (no header, no data).") from None
        first = next(rows, None)
        rows.close()
        if first is None:
            raise fail(self.path, "the file has a header but no data rows.")
        return [c.strip() for c in header], header_line, first[1]

    def _n_lines_after_header(self):
        """Physical lines after the header (a last line without its newline counts)."""
        count, last = 0, "\n"
        with open(self.path, encoding=self.encoding, newline="") as handle:
            for chunk in iter(lambda: handle.read(_CHUNK), ""):
                count += chunk.count("\n")
                last = chunk[-1]
        return count + (last != "\n") - self.header_line

    def _dtype(self, name, kind, hand_as_text):
        if kind == "time":  # integer stamps (nanoseconds) kept exact when the first one is
            first = self.first_row[self.header.index(name)].strip()
            integer = first.lstrip("+-").isdigit() and first.isascii()
            return np.int64 if integer and abs(int(first)) < 2**63 else float
        if kind == "bool" or (kind == "hand" and hand_as_text):
            return f"S{_TEXT_WIDTH}"  # bytes: a quarter of the memory of str
        return float

    def _loadtxt(self, spec, hand_as_text):
        index = [self.header.index(name) for name, _ in spec]
        dtype = np.dtype([(f"c{k}", self._dtype(*s, hand_as_text)) for k, s in enumerate(spec)])
        with warnings.catch_warnings():
            # NumPy < 1.25 truncates "0.01" into an integer column with only a warning (later
            # versions raise): make it the ValueError that sends the column to the slow path.
            warnings.simplefilter("error", DeprecationWarning)
            try:
                return self._loadtxt_as(index, dtype)
            except DeprecationWarning as exc:
                raise ValueError(str(exc)) from None

    def _loadtxt_as(self, index, dtype):
        return np.loadtxt(
            self.path,
            delimiter=",",
            comments=None,
            quotechar='"',
            skiprows=self.header_line,
            usecols=index,
            dtype=dtype,
            encoding=self.encoding,
            ndmin=1,
        )

    def _fast(self, spec):
        """The columns by :func:`numpy.loadtxt`, or None if it cannot read them exactly."""
        try:
            table = self._loadtxt(spec, hand_as_text=False)
        except (ValueError, UnicodeDecodeError, OverflowError):
            if not any(kind == "hand" for _, kind in spec):
                return None
            try:  # a std_msgs/Bool log: True / False in the hand column
                table = self._loadtxt(spec, hand_as_text=True)
            except (ValueError, UnicodeDecodeError, OverflowError):
                return None
        n = table.shape[0]
        if n != self._n_lines_after_header():  # blank lines: line numbers need the slow path
            return None
        columns = {}
        for k, (name, kind) in enumerate(spec):
            values = table[f"c{k}"]
            if values.dtype.kind == "S":
                values = _text_values(values, kind)
                if values is None:
                    return None
            columns[name] = values
        return columns, np.arange(self.header_line + 1, self.header_line + 1 + n)

    def _exact(self, spec):
        """The columns row by row, naming the line and column of the first problem."""
        index = [self.header.index(name) for name, _ in spec]
        values, lines = [[] for _ in spec], []
        rows = self._rows()
        next(rows)  # the header
        for line, row in rows:
            if len(row) != len(self.header):
                raise fail(
                    self.path,
                    f"line {line} has {len(row)} fields, but the header has {len(self.header)}.",
                )
            lines.append(line)
            for column, i in zip(values, index, strict=True):
                column.append(row[i])
        lines = np.array(lines)
        columns = {
            name: parse(v, kind, source=self.source, name=name, rows=lines, row_word="line")
            for (name, kind), v in zip(spec, values, strict=True)
        }
        return columns, lines

    def columns(self, spec):
        """``({name: array}, line numbers)`` of the columns ``spec = [(name, kind), ...]``."""
        return self._fast(spec) or self._exact(spec)
