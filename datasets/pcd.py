"""Read and write one PCD file (PCL's point-cloud format), with errors that name the file.

pypcd4 is the library underneath: its :class:`pypcd4.MetaData` validates the header values and
composes the header we write, its type tables map PCD types to numpy, and its LZF codec
(``python-lzf``, a pypcd4 dependency) handles ``binary_compressed`` data. We do the rest
ourselves, because pypcd4 1.5 gets these wrong (each checked against real files in
tests/test_pcd_io.py):

- header: it decodes bytes as UTF-8 (a non-PCD file raises ``UnicodeDecodeError``), would read a
  newline-less binary file whole as one "line", stops after 10 header lines, cannot tell a missing
  ``VIEWPOINT`` (the most common user mistake) from an identity one, and renames ``_`` padding
  fields to random names;
- ``ascii``: it splits on single spaces only (tabs, repeated or trailing spaces fail), returns a
  0-d array for a one-point file, silently accepts fewer rows than ``POINTS``, and writes floats
  with ``%.10f`` (lossy for float64 and small float32) and packed ``rgb`` as a float (PCL writes
  it as a uint32 because several opaque colours are NaN as floats);
- ``binary``: a truncated body raises a bare numpy ``ValueError``, and the array it returns is a
  read-only view of a ``bytes`` object;
- ``binary_compressed``: a corrupt LZF block raises ``TypeError``; COUNT>1 fields are laid out
  element by element instead of PCL's field by field (each point's COUNT values together); and
  incompressible data is silently written as ``binary`` instead.

In memory a COUNT>1 field is one numpy sub-array field (``("n", "<f4", (3,))``), so the structured
array has exactly the file's fields, dtypes and order. ``_`` padding fields are dropped on read,
as PCL does: they hold no data.
"""

from __future__ import annotations

import os
import re
import struct
import tempfile
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import lzf
import numpy as np
from pydantic import ValidationError
from pypcd4 import Encoding, MetaData
from pypcd4.pypcd4 import NUMPY_TYPE_TO_PCD_TYPE, PCD_TYPE_TO_NUMPY_TYPE

from dynbench.datasets.pcd_encodings import PCD_ENCODINGS
from dynbench.harness.errors import InputError

IDENTITY_VIEWPOINT = np.array([0, 0, 0, 1, 0, 0, 0], np.float64)

#: A header longer than this is not a PCD header (PCL's own headers are ~200 bytes).
_MAX_HEADER_BYTES = 64 * 1024
_HEADER_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
#: Field names PCL packs as float32 bit patterns; PCL writes them as uint32 integers in ascii.
_PACKED_COLOUR_FIELDS = ("rgb", "rgba")
_INTEGER_TOKEN = re.compile(r"^\+?[0-9]+$")


@dataclass
class PcdField:
    """One field of the header: PCD type letter (F, U, I), byte size and element count."""

    name: str
    type: str
    size: int
    count: int = 1


@dataclass
class PcdHeader:
    fields: list[PcdField]
    width: int
    height: int
    points: int
    viewpoint: np.ndarray
    #: ``False`` when the file has no VIEWPOINT line (``viewpoint`` is then the identity).
    has_viewpoint: bool
    encoding: str
    data_offset: int
    #: Offsets (in bytes, within one point) of the fields kept; ``_`` padding fields are skipped.
    point_size: int = 0
    field_offsets: list[int] = field(default_factory=list)


@dataclass
class PcdCloud:
    """One PCD file in memory.

    ``points``: structured array with the file's fields, dtypes and order (COUNT>1 fields as
    sub-arrays); ``viewpoint``: ``tx ty tz qw qx qy qz`` float64; ``encoding``: the DATA kind.
    """

    points: np.ndarray
    viewpoint: np.ndarray
    encoding: str
    has_viewpoint: bool = True
    width: int = 0
    height: int = 1

    @property
    def fields(self) -> list[PcdField]:
        return pcd_fields(self.points.dtype)

    def xyz(self) -> np.ndarray:
        return _xyz_of(self.points)


# --------------------------------------------------------------------------------------------
# dtypes <-> PCD field schema


def pcd_fields(dtype: np.dtype) -> list[PcdField]:
    """The PCD field schema of a structured dtype (raises ``ValueError`` for unsupported types)."""
    if dtype.names is None:
        raise ValueError("points must be a structured array with named fields")
    schema = []
    for name in dtype.names:
        sub = dtype.fields[name][0]
        base, shape = (sub.subdtype if sub.subdtype is not None else (sub, ()))
        base = base.newbyteorder("<") if base.byteorder == ">" else base
        if np.dtype(base) not in NUMPY_TYPE_TO_PCD_TYPE:
            raise ValueError(f"field {name!r} has dtype {base}, which PCD cannot store")
        if len(shape) > 1:
            raise ValueError(f"field {name!r} has shape {shape}; PCD stores only flat COUNT fields")
        letter, size = NUMPY_TYPE_TO_PCD_TYPE[np.dtype(base)]
        schema.append(PcdField(name, letter, size, int(shape[0]) if shape else 1))
    return schema


def numpy_dtype(fields: list[PcdField]) -> np.dtype:
    """The packed little-endian structured dtype of a PCD field schema."""
    parts = []
    for f in fields:
        base = np.dtype(PCD_TYPE_TO_NUMPY_TYPE[(f.type, f.size)])
        parts.append((f.name, base) if f.count == 1 else (f.name, base, (f.count,)))
    return np.dtype(parts)


# --------------------------------------------------------------------------------------------
# reading


def read_pcd_header(path: str | PathLike[str]) -> PcdHeader:
    """Parse and check the header of ``path``; raises :class:`InputError` naming the file."""
    path = Path(path)
    try:
        with open(path, "rb") as fp:
            head = fp.read(_MAX_HEADER_BYTES)
    except FileNotFoundError:
        raise InputError("file does not exist", path) from None
    except IsADirectoryError:
        raise InputError("is a folder, not a PCD file", path) from None
    except OSError as err:
        raise InputError(f"cannot read: {err.strerror}", path) from None
    return _parse_header(head, path)


def _parse_header(head: bytes, path: Path) -> PcdHeader:
    # Our own line reader (see the module docstring for why not pypcd4's).
    lines: list[str] = []
    offset = 0
    has_viewpoint = False
    while True:
        end = head.find(b"\n", offset)
        if end < 0:
            if not lines:
                raise InputError("not a PCD file (no header)", path)
            raise InputError("not a PCD file: the header has no DATA line", path)
        raw = head[offset:end]
        offset = end + 1
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise InputError("not a PCD file (the header is not text)", path) from None
        if not line or line.startswith("#"):
            continue
        key = line.split(None, 1)[0].upper()
        if key not in _HEADER_KEYS:
            raise InputError(f"not a PCD file: unknown header line {line[:60]!r}", path)
        if key == "VIEWPOINT":
            has_viewpoint = True
        lines.append(line)
        if key == "DATA":
            break
    keys = [ln.split(None, 1)[0].upper() for ln in lines]
    for required in ("FIELDS", "SIZE", "TYPE", "WIDTH", "POINTS", "DATA"):
        if required not in keys:
            raise InputError(f"bad PCD header: no {required} line", path)
    data_kind = lines[-1].split()[1].lower() if len(lines[-1].split()) > 1 else ""
    if data_kind == "binaryscompressed":  # an old PCL typo that PCL still reads
        data_kind = "binary_compressed"
    if data_kind not in PCD_ENCODINGS:
        raise InputError(f"unknown DATA kind {data_kind!r} (expected ascii, binary or binary_compressed)", path)
    if "COUNT" not in keys:  # optional in PCD 0.7: one element per field
        n_fields = len(lines[keys.index("FIELDS")].split()) - 1
        lines.insert(-1, "COUNT " + " ".join(["1"] * n_fields))
    try:
        meta = MetaData.parse_header(lines)
    except ValidationError as err:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in err.errors()[:3])
        raise InputError(f"bad PCD header: {problems}", path) from None
    except ValueError as err:
        raise InputError(f"bad PCD header: {err}", path) from None
    names = [ln.split()[1:] for ln in lines if ln.split()[0].upper() == "FIELDS"][0]
    n = len(names)
    if not (len(meta.size) == len(meta.type) == len(meta.count) == n):
        raise InputError(
            f"bad PCD header: {n} FIELDS but {len(meta.size)} SIZE, {len(meta.type)} TYPE, "
            f"{len(meta.count)} COUNT values",
            path,
        )
    fields, offsets, point_size = [], [], 0
    for name, letter, size, count in zip(names, meta.type, meta.size, meta.count):
        if (letter, size) not in PCD_TYPE_TO_NUMPY_TYPE:
            raise InputError(f"bad PCD header: field {name!r} has TYPE {letter} with SIZE {size}", path)
        if name != "_":
            fields.append(PcdField(name, letter, size, count))
            offsets.append(point_size)
        point_size += size * count
    kept = [f.name for f in fields]
    if len(set(kept)) != len(kept):
        raise InputError(f"bad PCD header: repeated field names in {kept}", path)
    if meta.width * meta.height != meta.points:
        raise InputError(
            f"bad PCD header: WIDTH {meta.width} x HEIGHT {meta.height} is not POINTS {meta.points}", path
        )
    return PcdHeader(
        fields=fields,
        width=meta.width,
        height=meta.height,
        points=meta.points,
        viewpoint=np.array(meta.viewpoint, np.float64),
        has_viewpoint=has_viewpoint,
        encoding=data_kind,
        data_offset=offset,
        point_size=point_size,
        field_offsets=offsets,
    )


def _file_dtype(header: PcdHeader) -> np.dtype:
    """The on-disk record dtype, padding included (as unnamed gaps between the kept fields)."""
    packed = numpy_dtype(header.fields)
    return np.dtype(
        {
            "names": list(packed.names),
            "formats": [packed.fields[n][0] for n in packed.names],
            "offsets": header.field_offsets,
            "itemsize": header.point_size,
        }
    )


def read_pcd(path: str | PathLike[str]) -> PcdCloud:
    """Read one PCD file (any DATA kind, any fields). Raises :class:`InputError` naming the file."""
    path = Path(path)
    header = read_pcd_header(path)
    points = _read_body(path, header, header.fields)
    return PcdCloud(points, header.viewpoint, header.encoding, header.has_viewpoint, header.width, header.height)


def read_pcd_fields(path: str | PathLike[str], names: list[str]) -> tuple[PcdHeader, dict[str, np.ndarray]]:
    """Only the named fields of ``path`` (each a plain array), read without decoding the rest
    where the encoding allows (``binary``: strided views of one read; ``binary_compressed``:
    slices of the decompressed block)."""
    path = Path(path)
    header = read_pcd_header(path)
    by_name = {f.name: f for f in header.fields}
    missing = [n for n in names if n not in by_name]
    if missing:
        have = " ".join(by_name) or "none"
        raise InputError(f"has no field {' '.join(missing)} (fields: {have})", path)
    points = _read_body(path, header, [by_name[n] for n in names])
    return header, {n: points[n] for n in names}


def read_pcd_xyz(path: str | PathLike[str]) -> np.ndarray:
    """The points of ``path`` as an (N, 3) float32 array: the fast path for scans and maps."""
    path = Path(path)
    header = read_pcd_header(path)
    start = _packed_xyz_column(header)
    if start is not None and header.points:
        _check_binary_size(path, header)
        return _read_packed_xyz(path, header, start)
    _, cols = read_pcd_fields(path, ["x", "y", "z"])
    out = np.empty((len(cols["x"]), 3), np.float32)
    for i, name in enumerate(("x", "y", "z")):
        out[:, i] = cols[name]
    return out


#: Points per chunk of the xyz fast path: 64 Ki points (1 MiB at 16 bytes) stay in the CPU cache.
_XYZ_CHUNK_POINTS = 1 << 16


def _read_packed_xyz(path: Path, header: PcdHeader, start: int) -> np.ndarray:
    # The common DynamicMap layout (float32 x y z side by side): read the body chunk by chunk
    # into a small float32 matrix and copy its three columns out while the chunk is still in
    # cache; 2-3x faster than reading the whole body and copying afterwards.
    per_point = header.point_size // 4
    out = np.empty((header.points, 3), np.float32)
    buffer = np.empty((min(_XYZ_CHUNK_POINTS, header.points), per_point), "<f4")
    with open(path, "rb") as fp:
        fp.seek(header.data_offset)
        for first in range(0, header.points, len(buffer)):
            chunk = buffer[: min(len(buffer), header.points - first)]
            if fp.readinto(memoryview(chunk).cast("B")) != chunk.nbytes:
                raise InputError("truncated: the file got shorter while it was read", path)
            target = out[first : first + len(chunk)]
            for axis in range(3):  # three 1-D copies beat one (N, 3) strided copy by ~3x
                target[:, axis] = chunk[:, start + axis]
    return out


def _packed_xyz_column(header: PcdHeader) -> int | None:
    """The float32 column of ``x`` when a binary file stores float32 x, y, z side by side."""
    if header.encoding != "binary" or header.point_size % 4:
        return None
    by_name = {f.name: (f, o) for f, o in zip(header.fields, header.field_offsets)}
    if not all(n in by_name for n in "xyz"):
        return None
    x_offset = by_name["x"][1]
    for i, name in enumerate("xyz"):
        f, offset = by_name[name]
        if (f.type, f.size, f.count) != ("F", 4, 1) or offset != x_offset + 4 * i:
            return None
    return x_offset // 4 if x_offset % 4 == 0 else None


def _check_binary_size(path: Path, header: PcdHeader) -> None:
    needed = header.points * header.point_size
    available = path.stat().st_size - header.data_offset
    if available < needed:
        raise InputError(
            f"truncated: DATA binary needs {needed} bytes for {header.points} points, file has {available}", path
        )


def _read_body(path: Path, header: PcdHeader, wanted: list[PcdField]) -> np.ndarray:
    names = [f.name for f in wanted]
    if header.points == 0:
        return np.empty(0, numpy_dtype(wanted))
    if header.encoding == "binary":
        return _read_binary(path, header, names)
    if header.encoding == "binary_compressed":
        return _read_binary_compressed(path, header, wanted)
    return _read_ascii(path, header)[names] if names != [f.name for f in header.fields] else _read_ascii(path, header)


def _read_binary(path: Path, header: PcdHeader, names: list[str]) -> np.ndarray:
    # One np.fromfile: a writable array, read at disk speed, after we checked the byte count.
    _check_binary_size(path, header)
    packed = numpy_dtype(header.fields)
    all_fields = names == [f.name for f in header.fields]
    if packed.itemsize == header.point_size:  # no padding: the records are already packed
        records = np.fromfile(path, dtype=packed, count=header.points, offset=header.data_offset)
        if all_fields:
            return records
    else:
        records = np.fromfile(path, dtype=_file_dtype(header), count=header.points, offset=header.data_offset)
    out = np.empty(header.points, numpy_dtype([f for f in header.fields if f.name in names]))
    for name in out.dtype.names:
        out[name] = records[name]
    return out


def _read_binary_compressed(path: Path, header: PcdHeader, wanted: list[PcdField]) -> np.ndarray:
    with open(path, "rb") as fp:
        fp.seek(header.data_offset)
        sizes = fp.read(8)
        if len(sizes) < 8:
            raise InputError("truncated: DATA binary_compressed has no block sizes", path)
        compressed_size, uncompressed_size = struct.unpack("<II", sizes)
        expected = header.points * header.point_size
        if uncompressed_size != expected:
            raise InputError(
                f"corrupt binary_compressed data: block holds {uncompressed_size} bytes, "
                f"{header.points} points need {expected}",
                path,
            )
        block = fp.read(compressed_size)
    if len(block) < compressed_size:
        raise InputError(
            f"truncated: compressed block of {compressed_size} bytes, file has {len(block)}", path
        )
    try:
        raw = lzf.decompress(block, uncompressed_size)
    except (ValueError, OSError) as err:
        raise InputError(f"corrupt LZF block in binary_compressed data ({err})", path) from None
    if raw is None or len(raw) != uncompressed_size:
        raise InputError("corrupt LZF block in binary_compressed data", path)
    # PCL's layout: field after field, each holding every point's COUNT values together.
    out = np.empty(header.points, numpy_dtype(wanted))
    starts = {}
    for f, field_offset in zip(header.fields, header.field_offsets):
        starts[f.name] = header.points * field_offset  # padding fields take their share too
    for f in wanted:
        base = np.dtype(PCD_TYPE_TO_NUMPY_TYPE[(f.type, f.size)])
        n_values = header.points * f.count
        column = np.frombuffer(raw, base, count=n_values, offset=starts[f.name])
        out[f.name] = column if f.count == 1 else column.reshape(header.points, f.count)
    return out


def _read_ascii(path: Path, header: PcdHeader) -> np.ndarray:
    # Our own: split on any whitespace (tabs, repeated and trailing spaces), one row per point.
    with open(path, "rb") as fp:
        fp.seek(header.data_offset)
        try:
            body = fp.read().decode("ascii")
        except UnicodeDecodeError:
            raise InputError("DATA ascii holds bytes that are not text", path) from None
    rows = [row for row in body.splitlines() if row.strip()]
    if len(rows) != header.points:
        raise InputError(f"truncated: DATA ascii has {len(rows)} rows, header says POINTS {header.points}", path)
    file_fields = [f for f in _all_fields_with_padding(header)]
    n_columns = sum(f.count for f in file_fields)
    tokens = body.split()
    if len(tokens) != header.points * n_columns:
        bad = next(i for i, row in enumerate(rows) if len(row.split()) != n_columns)
        what = "truncated: DATA ascii last row" if bad == len(rows) - 1 else f"DATA ascii row {bad + 1}"
        raise InputError(f"{what} has {len(rows[bad].split())} values, the header has {n_columns}", path)
    table = np.array(tokens).reshape(header.points, n_columns)
    out = np.empty(header.points, numpy_dtype(header.fields))
    column = 0
    for f in file_fields:
        if f.name == "_":
            column += f.count
            continue
        base = np.dtype(PCD_TYPE_TO_NUMPY_TYPE[(f.type, f.size)])
        values = table[:, column : column + f.count]
        try:
            parsed = _parse_ascii_column(values, base, f.name)
        except (ValueError, OverflowError):
            raise InputError(f"DATA ascii field {f.name!r}: a value is not a valid {base}", path) from None
        out[f.name] = parsed[:, 0] if f.count == 1 else parsed
        column += f.count
    return out


def _parse_ascii_column(values: np.ndarray, base: np.dtype, name: str) -> np.ndarray:
    if name in _PACKED_COLOUR_FIELDS and base == np.float32:
        flat = values.ravel()
        if all(_INTEGER_TOKEN.match(t) for t in flat):
            return np.array([int(t) for t in flat], np.uint32).view(np.float32).reshape(values.shape)
    strings = values
    if base.kind == "f":
        return strings.astype(base)
    wide = strings.astype(np.int64) if base != np.uint64 else strings.astype(np.uint64)
    if wide.size and (wide.min() < np.iinfo(base).min or wide.max() > np.iinfo(base).max):
        raise OverflowError
    return wide.astype(base)


def _all_fields_with_padding(header: PcdHeader) -> list[PcdField]:
    """The header's fields in file order with ``_`` padding put back (for ascii columns)."""
    out, position = [], 0
    for f, offset in zip(header.fields, header.field_offsets):
        if offset > position:
            out.append(PcdField("_", "U", 1, offset - position))
        out.append(f)
        position = offset + f.size * f.count
    if header.point_size > position:
        out.append(PcdField("_", "U", 1, header.point_size - position))
    return out


def _xyz_of(points: np.ndarray) -> np.ndarray:
    out = np.empty((len(points), 3), np.float32)
    for i, name in enumerate(("x", "y", "z")):
        out[:, i] = points[name]
    return out


# --------------------------------------------------------------------------------------------
# writing


def write_pcd(
    path: str | PathLike[str],
    points: np.ndarray,
    viewpoint: np.ndarray | None = None,
    encoding: str = "binary",
    *,
    height: int = 1,
) -> None:
    """Write ``points`` (a structured array) to ``path`` atomically (temp file + ``os.replace``).

    ``viewpoint`` is ``tx ty tz qw qx qy qz`` (identity when ``None``). ``ascii`` writes every float
    with the shortest text that reads back to the same value, and packed ``rgb`` as an integer.
    """
    path = Path(path)
    if encoding not in PCD_ENCODINGS:
        raise InputError(f"unknown PCD encoding {encoding!r} (expected one of {', '.join(PCD_ENCODINGS)})", path)
    try:
        fields = pcd_fields(points.dtype)
    except ValueError as err:
        raise InputError(f"cannot write PCD: {err}", path) from None
    vp = IDENTITY_VIEWPOINT if viewpoint is None else np.asarray(viewpoint, np.float64).reshape(-1)
    if vp.shape != (7,):
        raise InputError(f"viewpoint must have 7 values (tx ty tz qw qx qy qz), got {vp.shape[0]}", path)
    n = len(points)
    if height < 1 or n % height:
        raise InputError(f"{n} points do not fill HEIGHT {height} rows", path)
    packed = np.ascontiguousarray(points.astype(numpy_dtype(fields), copy=False))
    meta = MetaData(
        fields=tuple(f.name for f in fields),
        size=tuple(f.size for f in fields),
        type=tuple(f.type for f in fields),
        count=tuple(f.count for f in fields),
        points=n,
        width=n // height,
        height=height,
        viewpoint=tuple(float(v) for v in vp),
        data=Encoding(encoding),
    )
    header = meta.compose_header().encode("ascii")
    with atomic_file(path) as fp:
        fp.write(header)
        if n == 0:
            return
        if encoding == "binary":
            fp.write(packed.tobytes())
        elif encoding == "binary_compressed":
            raw = b"".join(np.ascontiguousarray(packed[f.name]).tobytes() for f in fields)
            # LZF's worst case is len + len/32 + 1; leave room so it never gives up (pypcd4 does).
            block = lzf.compress(raw, len(raw) + len(raw) // 16 + 64)
            fp.write(struct.pack("<II", len(block), len(raw)))
            fp.write(block)
        else:
            fp.write(_ascii_body(packed, fields))


def _ascii_body(points: np.ndarray, fields: list[PcdField]) -> bytes:
    columns = []
    for f in fields:
        values = points[f.name].reshape(len(points), f.count)
        if f.name in _PACKED_COLOUR_FIELDS and values.dtype == np.float32:
            values = values.view(np.uint32)
        # numpy's str() of a float is the shortest text that round-trips for that dtype.
        columns.extend(values[:, i].astype(str) for i in range(f.count))
    table = np.stack(columns, axis=1)
    return ("\n".join(" ".join(row) for row in table.tolist()) + "\n").encode("ascii")


class atomic_file:
    """``with atomic_file(path) as fp:`` writes a temp file in the same folder, renamed on success."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def __enter__(self):
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, self.tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        except OSError as err:
            raise InputError(f"cannot write: {err.strerror}", self.path) from None
        self.fp = os.fdopen(fd, "wb")
        return self.fp

    def __exit__(self, exc_type, exc, tb):
        self.fp.close()
        if exc_type is None:
            os.replace(self.tmp, self.path)
        else:
            os.unlink(self.tmp)
        return False
