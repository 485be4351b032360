#!/usr/bin/env python3
"""Checks screenshots: each PNG exists, decodes, and is not a single flat colour.
With --differ A B: the two images differ visibly (the body changed shape).
With --similar A B TOL SHARE: the same picture drawn two ways: at most SHARE (a fraction) of the
pixels differ by more than TOL (0-255, largest of the three channels), every pixel compared.
With --bodies A...: a body is drawn where each screenshot's A.bodies.json (written by the
examples) says the camera sees one: the pixels inside the projected body boxes whose colour is
rare outside them (the background: sky, ground, shadows, panels) fill a share of the boxes and
of each large one, and span the boxes' union.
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


def body_check(path):
    import json
    width, height, bpp, rows = decode(path)
    boxes = json.load(open(path + ".bodies.json"))
    assert (boxes["width"], boxes["height"]) == (width, height), f"{path}: the boxes are for another size"
    rects = []
    for x0, y0, x1, y1 in boxes["boxes"]:
        x0, y0, x1, y1 = max(0, int(x0)), max(0, int(y0)), min(width, int(x1) + 1), min(height, int(y1) + 1)
        if x1 > x0 and y1 > y0:
            rects.append((x0, y0, x1, y1))
    assert rects, f"{path}: no body in view"
    step = 2  # every other pixel each way
    inside_rows = {}
    for y in range(0, height, step):
        spans = [(x0, x1) for x0, y0, x1, y1 in rects if y0 <= y < y1]
        inside_rows[y] = spans
    quantise = lambda row, x: (row[x] >> 4, row[x + 1] >> 4, row[x + 2] >> 4)
    background, outside = {}, 0
    for y in range(0, height, step):
        row, spans = rows[y], inside_rows[y]
        for x in range(0, width, step):
            if not any(a <= x < b for a, b in spans):
                q = quantise(row, x * bpp)
                background[q] = background.get(q, 0) + 1
                outside += 1
    rare = max(2, outside // 20000)  # a colour seen this often outside is background
    union = (min(r[0] for r in rects), min(r[1] for r in rects), max(r[2] for r in rects), max(r[3] for r in rects))
    fg_box = [width, height, -1, -1]
    per_rect = [[0, 0] for _ in rects]
    for y in range(0, height, step):
        row = rows[y]
        for x in range(union[0] - union[0] % step, union[2], step):
            hit = [i for i, (x0, y0, x1, y1) in enumerate(rects) if x0 <= x < x1 and y0 <= y < y1]
            if not hit:
                continue
            fg = background.get(quantise(row, x * bpp), 0) < rare
            for i in hit:
                per_rect[i][0] += 1
                per_rect[i][1] += fg
            if fg:
                fg_box = [min(fg_box[0], x), min(fg_box[1], y), max(fg_box[2], x), max(fg_box[3], y)]
    # all boxes together, and each of 500 samples or more (2000 pixels: a body near enough to
    # see; a crowd's far bodies are a few pixels, hidden behind others or past their last level)
    fills = [f / n for n, f in per_rect if n >= 500] or [1.0]
    overall = sum(f for _, f in per_rect) / max(1, sum(n for n, _ in per_rect))
    span_x = (fg_box[2] - fg_box[0]) / (union[2] - union[0])
    span_y = (fg_box[3] - fg_box[1]) / (union[3] - union[1])
    print(f"{path}: {len(rects)} body boxes; body pixels fill {100 * overall:.1f} % of them "
          f"({100 * min(fills):.1f} % at least of each large one) "
          f"and span {100 * span_x:.0f} % x {100 * span_y:.0f} % of their union")
    assert overall >= 0.08 and min(fills) >= 0.08, f"{path}: a body box is nearly empty ({100 * min(fills):.1f} % body pixels)"
    assert span_x >= 0.6 and span_y >= 0.6, f"{path}: the body pixels span {span_x:.2f} x {span_y:.2f} of the boxes"


def main(args):
    if args[0] == "--bodies":
        for path in args[1:]:
            body_check(path)
        return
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
