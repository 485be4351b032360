#!/usr/bin/env python3
"""Checks screenshots: each PNG exists, decodes, and is not a single flat colour.
With --differ A B: the two images differ visibly (the body changed shape).
With --similar A B TOL SHARE: the same picture drawn two ways: at most SHARE (a fraction) of the
pixels differ by more than TOL (0-255, largest of the three channels), every pixel compared.
Pure standard library (zlib), 8-bit RGB/RGBA PNGs as Bevy writes them."""
import struct, sys, zlib


def decode(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, chunks, ihdr = 8, [], None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            chunks.append(body)
        pos += 12 + length
    width, height, depth, colour = ihdr[:4]
    assert depth == 8 and colour in (2, 6), f"{path}: unsupported PNG (depth {depth}, colour type {colour})"
    bpp = 3 if colour == 2 else 4
    raw = zlib.decompress(b"".join(chunks))
    stride = width * bpp
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, bpp, rows


def pixels(image):
    width, height, bpp, rows = image
    for row in rows[::4]:
        for x in range(0, width * bpp, 4 * bpp):
            yield row[x:x + 3]


def main(args):
    if args[0] == "--similar":
        a, b = decode(args[1]), decode(args[2])
        tolerance, share = int(args[3]), float(args[4])
        assert a[:3] == b[:3], f"sizes differ: {a[:3]} against {b[:3]}"
        width, _, bpp, _ = a
        total = off = worst = 0
        for ra, rb in zip(a[3], b[3]):
            for x in range(0, width * bpp, bpp):
                d = max(abs(ra[x + c] - rb[x + c]) for c in range(3))
                total += 1
                worst = max(worst, d)
                off += d > tolerance
        print(f"{args[1]} vs {args[2]}: {off} of {total} pixels ({100 * off / total:.3f} %) differ by more than {tolerance}; largest difference {worst}")
        assert off <= share * total, f"more than {100 * share} % of the pixels differ by more than {tolerance}"
        return
    if args[0] == "--differ":
        a, b = decode(args[1]), decode(args[2])
        changed = sum(1 for p, q in zip(pixels(a), pixels(b)) if sum(abs(x - y) for x, y in zip(p, q)) > 30)
        total = sum(1 for _ in pixels(a))
        print(f"{args[1]} vs {args[2]}: {changed} of {total} sampled pixels differ")
        assert changed > total // 200, "the two screenshots look the same"
        return
    for path in args:
        image = decode(path)
        colours = set(pixels(image))
        print(f"{path}: {image[0]}x{image[1]}, {len(colours)} distinct colours in the sampled pixels")
        assert len(colours) > 50, f"{path}: nearly a single flat colour"


main(sys.argv[1:])
