#!/usr/bin/env python3
"""Writes the hostile PyTorch checkpoints `pt_*_shared.pt` etc. of tests/fuzz_regressions.rs.

Each is a `torch.save`-shaped zip (stored entries `archive/data.pkl`, `archive/data/KEY`) whose
pickle is written opcode by opcode, so no PyTorch is needed and nothing is ever unpickled:

- pt_memo_shared_400.pt: 400 dict entries naming one memoised tensor of a 256 KiB storage (a reader
  that copies each would make 100 MB of a 0.26 MB file);
- pt_overlapping_views_400.pt: 400 tensors, each a view of 60,000 of the 65,536 floats of one
  storage at offsets 0..399 (96 MB of views of a 0.26 MB file);
- pt_aliased_entries_300.pt: 300 storages whose zip entries all point at the same stored bytes
  (77 MB read from a 0.27 MB file);
- pt_reduce_memoised_tuple.pt: a memoised tuple of 200,000 items reduced 20,000 times (a reader
  that copies the argument tuple at each reduce does 4e9 copies).

Run from anywhere: python3 tests/fuzz_regressions/make_hostile_pt.py
"""
import struct
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
FLOATS = 65536


def uni(s: str) -> bytes:
    b = s.encode()
    return b"X" + struct.pack("<I", len(b)) + b


def intop(v: int) -> bytes:
    return b"K" + bytes([v]) if v < 256 else b"J" + struct.pack("<i", v)


def ints_tuple(values) -> bytes:
    return b"(" + b"".join(intop(v) for v in values) + b"t"


def storage(key: str, elements: int) -> bytes:
    return (b"(" + uni("storage") + b"ctorch\nFloatStorage\n" + uni(key) + uni("cpu")
            + intop(elements) + b"tQ")


def tensor(key: str, offset: int, size: int, elements: int = FLOATS) -> bytes:
    return (b"ctorch._utils\n_rebuild_tensor_v2\n(" + storage(key, elements) + intop(offset)
            + ints_tuple([size]) + ints_tuple([1]) + b"\x89" + b"ccollections\nOrderedDict\n)R"
            + b"tR")


def write(name: str, pickle: bytes, entries: dict, aliases: int = 0) -> None:
    path = HERE / name
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("archive/data.pkl", pickle)
        for key, data in entries.items():
            z.writestr(f"archive/data/{key}", data)
    if aliases:
        alias_entries(path, "archive/data/0", aliases)
    print(f"wrote {path} ({path.stat().st_size} bytes)")


def alias_entries(path: Path, target: str, count: int) -> None:
    """Rewrites the zip's central directory with `count` more entries `archive/data/1..count`,
    each pointing at the local header of `target` (same bytes, other names)."""
    data = path.read_bytes()
    eocd = data.rindex(b"PK\x05\x06")
    n, cd_size, cd_off = struct.unpack("<HII", data[eocd + 10:eocd + 20])
    cd = data[cd_off:cd_off + cd_size]
    records, at, found = [], 0, None
    for _ in range(n):
        name_len, extra_len, comment_len = struct.unpack("<HHH", cd[at + 28:at + 34])
        rec = cd[at:at + 46 + name_len + extra_len + comment_len]
        if cd[at + 46:at + 46 + name_len].decode() == target:
            found = rec
        records.append(rec)
        at += len(rec)
    assert found is not None
    name_len = struct.unpack("<H", found[28:30])[0]
    for k in range(1, count + 1):
        name = f"archive/data/{k}".encode()
        rec = found[:28] + struct.pack("<H", len(name)) + found[30:46] + name + found[46 + name_len:]
        records.append(rec)
    new_cd = b"".join(records)
    body = data[:cd_off]
    tail = data[eocd:eocd + 22]
    tail = tail[:8] + struct.pack("<HHII", len(records), len(records), len(new_cd), cd_off) + tail[20:]
    path.write_bytes(body + new_cd + tail)


def main() -> None:
    floats = struct.pack(f"<{FLOATS}f", *([0.5] * FLOATS))
    # 400 entries, one memoised tensor.
    p = b"\x80\x02}(" + uni("w0") + tensor("0", 0, FLOATS) + b"q\x00"
    p += b"".join(uni(f"w{k}") + b"h\x00" for k in range(1, 400)) + b"u."
    write("pt_memo_shared_400.pt", p, {"0": floats})
    # 400 overlapping views of one storage.
    p = b"\x80\x02}("
    for k in range(400):
        p += uni(f"v{k}") + tensor("0", k, 60000)
    p += b"u."
    write("pt_overlapping_views_400.pt", p, {"0": floats})
    # 300 storages, their entries aliases of one.
    p = b"\x80\x02}("
    for k in range(301):
        p += uni(f"s{k}") + tensor(str(k), 0, FLOATS)
    p += b"u."
    write("pt_aliased_entries_300.pt", p, {"0": floats}, aliases=300)
    # A memoised 200,000-item tuple reduced 20,000 times by an unknown callable, then an empty
    # dict as the result.
    p = b"\x80\x02" + b"cbuiltins\nprint\nq\x00" + ints_tuple([1] * 200000) + b"q\x01" + b"0"
    p += b"h\x00h\x01R0" * 20000
    p += b"}."
    write("pt_reduce_memoised_tuple.pt", p, {})


if __name__ == "__main__":
    main()
