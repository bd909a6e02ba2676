#!/usr/bin/env python3
"""Writes mask_23000x23000.png: a valid PNG header declaring a 23000 x 23000 8-bit grayscale
image with a tiny compressed body (the first rows only), the shape of a 0.5 MB mask that decoded
to 5 GB before its size was checked. Run from this folder: python3 make_hostile_png.py"""
import struct
import zlib

SIDE = 23000


def chunk(kind: bytes, data: bytes) -> bytes:
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def main() -> None:
    header = struct.pack(">IIBBBBB", SIDE, SIDE, 8, 0, 0, 0, 0)
    rows = b"".join(b"\x00" + b"\xff" * SIDE for _ in range(4))
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows, 9))
        + chunk(b"IEND", b"")
    )
    with open("mask_23000x23000.png", "wb") as f:
        f.write(png)


if __name__ == "__main__":
    main()
