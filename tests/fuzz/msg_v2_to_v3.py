#!/usr/bin/env python3
"""Rewrites the message fuzz corpus (tests/fuzz/corpus/msg/) from protocol
version 2 to 3 in place, so its inputs still reach the field decoders
instead of stopping at the version check: the header's version becomes 3;
a FRAME_REQ's f32 iso becomes nsurf = 1 and one surface (that iso, colour
0.9 0.8 0.7, opacity 1); a FRAMELET gains has_surf = 0 after pixels
(docs/PROTOCOL.md, Versions). The length field grows by the bytes
inserted. Inputs too short or damaged to parse that far only get the new
version. Files keep their names."""
import os
import struct
import sys

MAGIC = 0x31505452
FRAME_REQ, FRAMELET = 8, 9
ISO_AT = 16 + 8 + 40 + 8  # header, frame_id, camera + fov, width, height
SURF_AT = 16 + 8 + 4 + 3 + 24 + 4 + 4 + 4  # header .. pixels


def upgrade(b):
    if len(b) < 16:
        return b
    magic, ver, typ, plen = struct.unpack_from('<IHHI', b, 0)
    if magic != MAGIC or ver != 2:
        return b
    b = bytearray(b)
    struct.pack_into('<H', b, 4, 3)
    added = 0
    if typ == FRAME_REQ and len(b) >= ISO_AT + 4:
        iso = bytes(b[ISO_AT:ISO_AT + 4])
        b[ISO_AT:ISO_AT + 4] = struct.pack('<I', 1) + iso + struct.pack('<4f', 0.9, 0.8, 0.7, 1.0)
        added = 16
    elif typ == FRAMELET and len(b) >= SURF_AT:
        b[SURF_AT:SURF_AT] = bytes(1)
        added = 1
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
