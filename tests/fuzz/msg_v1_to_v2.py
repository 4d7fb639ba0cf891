#!/usr/bin/env python3
"""Rewrites the message fuzz corpus (tests/fuzz/corpus/msg/) from protocol
version 1 to 2 in place, so its inputs still reach the field decoders
instead of stopping at the version check: the header's version becomes 2,
a FRAMELET gains cpu_ms = 0 and pixels = 0 after render_ms, each FRAME
ranks entry gains the same two fields (docs/PROTOCOL.md, Versions). The
length field grows by the bytes inserted. Inputs too short or damaged to
parse that far only get the new version. Files keep their names (libFuzzer
does not need content hashes)."""
import os
import struct
import sys

MAGIC = 0x31505452
FRAMELET, FRAME = 9, 10
CPU_AT = 16 + 8 + 4 + 3 + 24 + 4  # header .. render_ms
NRANKS_AT = 16 + 8 + 4 + 4 + 1 + 1 + 4 + 4  # header .. total_ms


def upgrade(b):
    if len(b) < 16:
        return b
    magic, ver, typ, plen = struct.unpack_from('<IHHI', b, 0)
    if magic != MAGIC or ver != 1:
        return b
    b = bytearray(b)
    struct.pack_into('<H', b, 4, 2)
    added = 0
    if typ == FRAMELET and len(b) >= CPU_AT:
        b[CPU_AT:CPU_AT] = bytes(8)
        added = 8
    elif typ == FRAME and len(b) >= NRANKS_AT + 4:
        (n,) = struct.unpack_from('<I', b, NRANKS_AT)
        if n <= 256:
            at = NRANKS_AT + 4
            for _ in range(n):
                if len(b) < at + 8:
                    break
                b[at + 8:at + 8] = bytes(8)
                at += 16
                added += 8
    struct.pack_into('<I', b, 8, (plen + added) & 0xffffffff)
    return bytes(b)


def main():
    d = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(__file__), 'corpus', 'msg')
    n = 0
    for name in sorted(os.listdir(d)):
        p = os.path.join(d, name)
        with open(p, 'rb') as f:
            old = f.read()
        new = upgrade(old)
        if new != old:
            with open(p, 'wb') as f:
                f.write(new)
            n += 1
    print(f'{n} files rewritten in {d}')


if __name__ == '__main__':
    main()
