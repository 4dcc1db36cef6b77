#!/usr/bin/env python3
"""Converts binary PNM images (P5/P6, 8 bit) to PNG, standard library only,
so generated frames can be looked at on a machine without image tools.

usage: tools/pnm2png.py IN.ppm [OUT.png] [--crop X Y W H] [--scale N]
"""
import struct
import sys
import zlib


def read_pnm(path):
    with open(path, "rb") as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        fields.append(data[start:pos])
    pos += 1
    magic, w, h, maxval = fields[0], int(fields[1]), int(fields[2]), int(fields[3])
    if magic not in (b"P5", b"P6") or maxval != 255:
        sys.exit(f"{path}: only 8-bit P5/P6 is supported")
    channels = 3 if magic == b"P6" else 1
    return w, h, channels, data[pos:pos + w * h * channels]


def write_png(path, w, h, channels, pixels):
    raw = b"".join(b"\x00" + pixels[y * w * channels:(y + 1) * w * channels] for y in range(h))
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
    colour_type = 2 if channels == 3 else 0
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def main(argv):
    args = list(argv[1:])
    crop, scale = None, 1
    if "--crop" in args:
        i = args.index("--crop")
        crop = [int(v) for v in args[i + 1:i + 5]]
        del args[i:i + 5]
    if "--scale" in args:
        i = args.index("--scale")
        scale = int(args[i + 1])
        del args[i:i + 2]
    if not args:
        sys.exit(__doc__)
    src = args[0]
    dst = args[1] if len(args) > 1 else src.rsplit(".", 1)[0] + ".png"
    w, h, c, px = read_pnm(src)
    if crop:
        x0, y0, cw, ch = crop
        px = b"".join(px[((y0 + y) * w + x0) * c:((y0 + y) * w + x0 + cw) * c] for y in range(ch))
        w, h = cw, ch
    if scale > 1:  # nearest-neighbour zoom, to see single pixels
        rows = []
        for y in range(h):
            row = b"".join(px[(y * w + x) * c:(y * w + x + 1) * c] * scale for x in range(w))
            rows.extend([row] * scale)
        px, w, h = b"".join(rows), w * scale, h * scale
    write_png(dst, w, h, c, px)
    print(dst)


if __name__ == "__main__":
    main(sys.argv)
