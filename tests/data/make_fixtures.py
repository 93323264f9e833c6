#!/usr/bin/env python3
"""Regenerates the binary fixtures in tests/data (the text ones are written by hand).

Run from anywhere: python3 tests/data/make_fixtures.py. Deterministic: same bytes every run.
Known values are documented next to each file and asserted in tests/io/*_test.cpp.
"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def out(rel, data):
    path = os.path.join(HERE, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def las(minor=2, fmt=0, points=((1.0, 2.0, 3.0, 100),), scale=0.001, offset=(0.0, 0.0, 0.0),
        count=None, point_offset=None, signature=b"LASF", fmt_byte=None):
    """A LAS file: header + point records (X Y Z int32, intensity; the rest zero)."""
    header_size = {0: 227, 1: 227, 2: 227, 3: 235, 4: 375}[minor]
    rec_len = [20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67][fmt] if fmt <= 10 else 20
    n = len(points) if count is None else count
    h = bytearray(header_size)
    h[0:4] = signature
    h[24] = 1
    h[25] = minor
    h[26:26 + 9] = b"treerecon"
    struct.pack_into("<HIIBHI", h, 94, header_size,
                     header_size if point_offset is None else point_offset, 0,
                     fmt if fmt_byte is None else fmt_byte, rec_len, n if fmt < 6 else 0)
    struct.pack_into("<3d", h, 131, scale, scale, scale)
    struct.pack_into("<3d", h, 155, *offset)
    if minor >= 4:
        struct.pack_into("<Q", h, 247, n)
    body = bytearray()
    for x, y, z, i in points:
        r = bytearray(rec_len)
        struct.pack_into("<iiiH", r, 0, round((x - offset[0]) / scale), round((y - offset[1]) / scale),
                         round((z - offset[2]) / scale), i)
        body += r
    return bytes(h) + bytes(body)


def ply_binary(endian, header_props, rows, count=None, extra=b""):
    """Binary PLY with one vertex element; header_props = [(type, name, struct code)]."""
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    n = len(rows) if count is None else count
    head = "ply\nformat %s 1.0\nelement vertex %d\n" % (fmt, n)
    head += "".join("property %s %s\n" % (t, name) for t, name, _ in header_props)
    head += "end_header\n"
    codes = endian + "".join(c for _, _, c in header_props)
    body = b"".join(struct.pack(codes, *row) for row in rows)
    return head.encode() + body + extra


# --- good fixtures -----------------------------------------------------------------------------

# Big endian, every PLY type under both spellings. Rows: (x, y, z, then 13 more values).
ALL_TYPES = [
    ("float", "x", "f"), ("double", "y", "d"), ("float32", "z", "f"),
    ("char", "c", "b"), ("uchar", "uc", "B"), ("short", "s", "h"), ("ushort", "us", "H"),
    ("int", "i", "i"), ("uint", "ui", "I"), ("int8", "i8", "b"), ("uint8", "u8", "B"),
    ("int16", "i16", "h"), ("uint16", "u16", "H"), ("int32", "i32", "i"), ("uint32", "u32", "I"),
    ("float64", "f64", "d"),
]
ROWS = [
    (1.5, -2.25, 3.0, -128, 255, -32768, 65535, -2147483648, 4294967295, 127, 0, 32767, 0, 2147483647, 0, 0.125),
    (4.0, 5.0, 6.5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0),
]
out("ply/all_types_be.ply", ply_binary(">", ALL_TYPES, ROWS))
out("ply/all_types_le.ply", ply_binary("<", ALL_TYPES, ROWS))

# Big-endian cloud with normals, ushort colours and intensity (3 points).
out("ply/cloud_be.ply", ply_binary(">", [
    ("double", "x", "d"), ("double", "y", "d"), ("double", "z", "d"),
    ("float", "nx", "f"), ("float", "ny", "f"), ("float", "nz", "f"),
    ("ushort", "red", "H"), ("ushort", "green", "H"), ("ushort", "blue", "H"),
    ("float", "scalar_Intensity", "f")],
    [(512345.678, 5412345.678, 401.25, 0, 0, 1, 65535, 32768, 0, 10.0),
     (512345.679, 5412345.680, 401.5, 0, 1, 0, 256, 512, 1024, 20.0),
     (512346.0, 5412346.0, 402.0, 1, 0, 0, 0, 0, 255, 30.0)]))

# --- bad fixtures ------------------------------------------------------------------------------

XYZ = [("float", "x", "f"), ("float", "y", "f"), ("float", "z", "f")]
full = ply_binary("<", XYZ, [(float(i), float(2 * i), float(3 * i)) for i in range(10)])
out("bad/truncated.ply", full[:len(full) - 18])  # 10 vertices promised, 8.5 present
out("bad/lying_vertex_count.ply", ply_binary("<", XYZ, [(1.0, 2.0, 3.0)] * 3, count=1000000000))
out("bad/no_end_header.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n")
out("bad/empty.ply", b"")

out("bad/bad_signature.las", las(signature=b"LASX"))
out("bad/truncated.las", las(points=[(1.0, 2.0, 3.0, 1)] * 3, count=10))
out("bad/offset_past_end.las", las(point_offset=5000))
out("bad/format11.las", las(fmt=11, fmt_byte=11))
out("bad/compressed.las", las(fmt=3, fmt_byte=3 | 0x80))
out("bad/tree.laz", las(fmt=3, fmt_byte=3 | 0x80))
out("bad/empty.las", b"")
