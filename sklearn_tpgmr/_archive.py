"""Inspect a skops archive before anything in it is read: sizes, references and named types.

skops builds its node tree (reading every stored array into memory) before it checks the types
against the allow-list, so a small file whose arrays are compressed zeros, or that names one
array many times, exhausts memory before the refusal. Everything here reads only the zip's
directory, ``schema.json`` (bounded) and the few header bytes of each ``.npy`` member.

The declared sizes can be trusted as bounds: :mod:`zipfile` stops decompressing a member at its
declared size and then checks its CRC, so a member that lies about its size fails to read rather
than expanding past it.
"""

import io
import json
import struct
import zipfile

import numpy as np
from numpy.lib import format as npy_format

# A model file of this package has a few hundred members and a directory of some kilobytes.
MAX_MEMBERS = 10_000
MAX_DIRECTORY_BYTES = 2**24
_EOCD = b"PK\x05\x06"  # end of central directory record: 22 bytes plus a comment <= 65535 bytes
_EOCD_SEARCH = 22 + 65535
# Compression ratios are only judged on members large enough to matter.
_RATIO_FLOOR_BYTES = 2**20
# Array types the file may store directly (object arrays hold nodes of their own).
_ARRAY_KINDS = set("biufcSUM")


class ArchiveError(ValueError):
    """The archive breaks a limit or is not a well-formed skops file (message says which)."""


def check_directory(handle, name, max_bytes):
    """Refuse an archive whose size, member count or directory size is out of bounds.

    Read from the end-of-directory record alone, before :class:`zipfile.ZipFile` parses (and
    holds in memory) one entry per member.
    """
    size = handle.seek(0, io.SEEK_END)
    if size > max_bytes:
        raise ArchiveError(
            f"{name} is {size} bytes, more than the limit max_bytes={max_bytes}; pass a larger "
            "max_bytes if you trust its size."
        )
    handle.seek(max(0, size - _EOCD_SEARCH))
    tail = handle.read()
    at = tail.rfind(_EOCD)
    if at < 0 or len(tail) - at < 22:
        return  # not a zip: zipfile says so, and the caller turns that into a message
    entries, directory_bytes = struct.unpack("<HI", tail[at + 10 : at + 16])
    if entries > MAX_MEMBERS or directory_bytes > MAX_DIRECTORY_BYTES:
        raise ArchiveError(
            f"{name} lists {entries} members in a {directory_bytes}-byte directory; a model file "
            f"has at most {MAX_MEMBERS} members and {MAX_DIRECTORY_BYTES} bytes of directory."
        )


def _nodes(schema, name):
    """Every node (dict with ``__module__`` and ``__class__``) of the schema, iteratively."""
    stack = [schema]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            if "__module__" in item or "__class__" in item:
                module, cls = item.get("__module__"), item.get("__class__")
                if not isinstance(module, str) or not isinstance(cls, str):
                    raise ArchiveError(
                        f"{name}: schema.json has a node whose __module__ / __class__ are not "
                        f"strings ({module!r}, {cls!r})."
                    )
                yield item
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)


def read_schema(archive, name, max_bytes):
    """``schema.json`` parsed, after checking its size; ArchiveError if absent or not JSON."""
    try:
        info = archive.getinfo("schema.json")
    except KeyError:
        raise ArchiveError(
            f"{name} is a zip archive without schema.json: not a skops file."
        ) from None
    if info.file_size > max_bytes:
        raise ArchiveError(
            f"{name}: schema.json is {info.file_size} bytes, more than max_bytes={max_bytes}."
        )
    try:
        schema = json.loads(archive.read(info))
    except (ValueError, RecursionError) as exc:  # JSONDecodeError and UnicodeDecodeError
        raise ArchiveError(f"{name}: schema.json is not valid JSON ({exc}).") from None
    if not isinstance(schema, dict):
        raise ArchiveError(f"{name}: schema.json holds a {type(schema).__name__}, not an object.")
    return schema, info.file_size


def _array_bytes(archive, info, name):
    """Bytes the stored ``.npy`` member expands to, after checking its header against its size."""
    with archive.open(info) as member:
        try:
            version = npy_format.read_magic(member)
            if version == (1, 0):
                shape, _, dtype = npy_format.read_array_header_1_0(member)
            else:
                shape, _, dtype = npy_format.read_array_header_2_0(member)
        except ValueError as exc:
            raise ArchiveError(
                f"{name}: {info.filename} is not a NumPy array file ({exc})."
            ) from None
        header = member.tell()
    if dtype.kind not in _ARRAY_KINDS:
        raise ArchiveError(f"{name}: {info.filename} stores an array of dtype {dtype}.")
    expected = header + int(np.prod(shape, dtype=object)) * dtype.itemsize
    if expected != info.file_size:
        raise ArchiveError(
            f"{name}: {info.filename} declares shape {shape} of {dtype} ({expected} bytes) but "
            f"holds {info.file_size} bytes: the file is damaged or was edited."
        )
    return info.file_size


def _check_ratios(archive, name, max_ratio):
    for info in archive.infolist():
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > _RATIO_FLOOR_BYTES and ratio > max_ratio:
            raise ArchiveError(
                f"{name}: {info.filename} expands {info.compress_size} bytes to "
                f"{info.file_size} (ratio {ratio:.0f}, limit max_ratio={max_ratio:g}); refusing a "
                "likely decompression bomb."
            )


def _member_bytes(archive, node, name, sizes):
    """Bytes an array node of the schema reads (its member's size, header checked once)."""
    member = node.get("file")
    if not isinstance(member, str):
        raise ArchiveError(f"{name}: schema.json has an array without a file name.")
    if member not in sizes:
        try:
            info = archive.getinfo(member)
        except KeyError:
            raise ArchiveError(
                f"{name}: schema.json refers to the array {member}, which the archive lacks: the "
                "file is truncated or was edited."
            ) from None
        sizes[member] = _array_bytes(archive, info, name)
    return sizes[member]


def inspect(archive, name, *, allowed, max_bytes, max_ratio):
    """Check a skops archive against the limits and the allow-list; return the schema.

    Raises
    ------
    ArchiveError
        A limit is exceeded (compression ratio, total expanded size counting every reference to
        an array), an array is missing or damaged, or ``schema.json`` is missing or malformed.
    UntrustedTypesFoundException
        ``schema.json`` names a type outside ``allowed`` (nothing was read besides).
    """
    from skops.io.exceptions import UntrustedTypesFoundException

    _check_ratios(archive, name, max_ratio)
    schema, total = read_schema(archive, name, max_bytes)
    untrusted, sizes = set(), {}
    for node in _nodes(schema, name):
        type_name = f"{node['__module__']}.{node['__class__']}"
        if type_name not in allowed:
            untrusted.add(type_name)
        if node.get("__loader__") == "NdArrayNode" and node.get("type") == "numpy":
            total += _member_bytes(archive, node, name, sizes)  # each reference is read again
            if total > max_bytes:
                raise ArchiveError(
                    f"{name}: its arrays expand to more than max_bytes={max_bytes} bytes "
                    "(counting each reference to an array); pass a larger max_bytes if you "
                    "trust the file."
                )
    if untrusted:
        raise UntrustedTypesFoundException(untrusted)
    return schema


def open_archive(handle, name):
    """``zipfile.ZipFile`` on ``handle``; a ValueError naming the problem if it is no zip."""
    handle.seek(0)
    start = handle.read(4)
    handle.seek(0)
    try:
        return zipfile.ZipFile(handle)
    except zipfile.BadZipFile as exc:
        if start[:2] == b"PK":
            raise ArchiveError(f"{name} is a damaged or truncated skops file ({exc}).") from None
        what = "a pickle or joblib file" if start[:1] == b"\x80" else "not a zip archive"
        raise ArchiveError(
            f"{name} is not a skops file ({what}); a pickle or joblib file must not be loaded "
            "unless you wrote it yourself."
        ) from None
