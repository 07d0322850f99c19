#!/usr/bin/env python3
"""Writes the glTF assets under assets/gltf/ (Python standard library only).

- sphere.gltf + sphere.bin: the analytic sphere of src/scene/surface.rs
  (radius 1; u = azimuth / 2 pi from +z towards +x, v from the south pole
  to the north pole) tessellated on a 64 x 32 uv grid, seam column
  duplicated, analytic normals, glTF texcoords (u, 1 - v), no tangents (so
  asperity generates MikkTSpace ones). The checks compare it with the
  analytic sphere.
- rounded-box.gltf + rounded-box.bin + rounded-box-height.png: a box of
  half-size 1 with edges rounded at radius 0.3, each face a 17 x 17 grid
  laid out in a 3 x 2 uv atlas; its material names the height map in its
  extras ({"asperity_height": "rounded-box-height.png"}): raised tiles on
  every face, zero along each chart's border so the relief meets itself
  across the box's edges.
- nodes.gltf + nodes.bin: node transforms and several meshes in one file.
  Mesh "pair" is a 16 x 8 uv sphere of radius 1 in two primitives (the
  southern and the northern half, each with its own vertices); mesh
  "quad" is a 4 x 4 grid on the unit square of the xz plane that no node
  instances. Node "root" (translation, a rotation about z, a uniform
  scale) has two children that both instance "pair": "arm" (translation,
  a rotation about y, a non-uniform scale) and "mirror" (a matrix: a
  rotation about x, then a scale with a negative x, then a translation).
  tests/gltf.rs composes the same transforms from the constants below.

Run from the repository root: python3 scripts/make_gltf.py
"""

import json
import math
import struct
import zlib
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "assets" / "gltf"


def write_png_grey(path, width, height, rows):
    """8-bit greyscale PNG; rows top first, each a bytes of width values."""
    raw = b"".join(b"\x00" + bytes(r) for r in rows)

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    path.write_bytes(png)


def write_gltf(stem, mesh_name, positions, normals, texcoords, indices, material):
    """One mesh, one triangle-list primitive, one .bin buffer."""
    pos = b"".join(struct.pack("<3f", *p) for p in positions)
    nor = b"".join(struct.pack("<3f", *n) for n in normals)
    tex = b"".join(struct.pack("<2f", *t) for t in texcoords)
    fmt = "<H" if len(positions) < 65536 else "<I"
    idx = b"".join(struct.pack(fmt, i) for i in indices)
    pad = (-len(idx)) % 4
    blob = pos + nor + tex + idx + b"\x00" * pad
    lo = [min(p[k] for p in positions) for k in range(3)]
    hi = [max(p[k] for p in positions) for k in range(3)]
    views = []
    offset = 0
    for data, target in ((pos, 34962), (nor, 34962), (tex, 34962), (idx, 34963)):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data), "target": target})
        offset += len(data)
    n = len(positions)
    doc = {
        "asset": {"version": "2.0", "generator": "asperity scripts/make_gltf.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": mesh_name}],
        "meshes": [
            {
                "name": mesh_name,
                "primitives": [
                    {
                        "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                        "indices": 3,
                        "mode": 4,
                        "material": 0,
                    }
                ],
            }
        ],
        "materials": [material],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {
                "bufferView": 3,
                "componentType": 5123 if fmt == "<H" else 5125,
                "count": len(indices),
                "type": "SCALAR",
            },
        ],
        "bufferViews": views,
        "buffers": [{"uri": stem + ".bin", "byteLength": len(blob)}],
    }
    (OUT / (stem + ".bin")).write_bytes(blob)
    (OUT / (stem + ".gltf")).write_text(json.dumps(doc, indent=1) + "\n")


def sphere(nu=64, nv=32, radius=1.0):
    """BaseSurface::Sphere::eval on the grid, as src/scene/mesh.rs lays it."""
    positions, normals, texcoords, indices = [], [], [], []
    for j in range(nv + 1):
        v = j / nv
        theta = math.pi * (v - 0.5)
        for i in range(nu + 1):
            u = i / nu
            # The seam's far column is evaluated at u = 0, bit for bit.
            phi = 2.0 * math.pi * (0.0 if i == nu else u)
            n = (math.cos(theta) * math.sin(phi), math.sin(theta), math.cos(theta) * math.cos(phi))
            if j in (0, nv):
                n = (0.0, 1.0 if j == nv else -1.0, 0.0)
            positions.append(tuple(radius * c for c in n))
            normals.append(n)
            texcoords.append((u, 1.0 - v))
    row = nu + 1
    for j in range(nv):
        for i in range(nu):
            a, b, c, d = j * row + i, j * row + i + 1, (j + 1) * row + i + 1, (j + 1) * row + i
            # Counter-clockwise seen from outside; the pole quads' degenerate
            # halves are left out.
            if j != 0:
                indices += [a, b, c]
            if j != nv - 1:
                indices += [a, c, d]
    material = {"name": "sphere", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0]}}
    write_gltf("sphere", "sphere", positions, normals, texcoords, indices, material)


# The box's six faces: (normal axis, sign) and the atlas cell (column, row).
FACES = [((0, 1), (0, 0)), ((0, -1), (1, 0)), ((1, 1), (2, 0)), ((1, -1), (0, 1)), ((2, 1), (1, 1)), ((2, -1), (2, 1))]
GUTTER = 0.02


def face_frame(axis, sign):
    """Unit vectors (a, b) across a face so that a x b = the outward normal."""
    e = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
    a, b = e[(axis + 1) % 3], e[(axis + 2) % 3]
    if sign < 0:
        a = tuple(-x for x in a)
    return a, b


def rounded_box(n=16, radius=0.3):
    positions, normals, texcoords, indices = [], [], [], []
    inner = 1.0 - radius
    for (axis, sign), (col, rowc) in FACES:
        a, b = face_frame(axis, sign)
        first = len(positions)
        for j in range(n + 1):
            for i in range(n + 1):
                s, t = 2.0 * i / n - 1.0, 2.0 * j / n - 1.0
                # Samples crowd towards the rounded border.
                s, t = math.sin(0.5 * math.pi * s), math.sin(0.5 * math.pi * t)
                c = [0.0, 0.0, 0.0]
                c[axis] = float(sign)
                for k in range(3):
                    c[k] += s * a[k] + t * b[k]
                core = [max(-inner, min(inner, x)) for x in c]
                d = [x - y for x, y in zip(c, core)]
                ln = math.sqrt(sum(x * x for x in d))
                nrm = [x / ln for x in d]
                positions.append(tuple(y + radius * x for x, y in zip(nrm, core)))
                normals.append(tuple(nrm))
                fu = GUTTER + (1.0 - 2.0 * GUTTER) * i / n
                fv = GUTTER + (1.0 - 2.0 * GUTTER) * j / n
                # asperity v = (row + fv) / 2; glTF t = 1 - v.
                texcoords.append(((col + fu) / 3.0, 1.0 - (rowc + fv) / 2.0))
        for j in range(n):
            for i in range(n):
                p = first + j * (n + 1) + i
                q, r, s_ = p + 1, p + n + 2, p + n + 1
                indices += [p, q, r, p, r, s_]
    material = {
        "name": "tiles",
        "pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.6, 0.5, 1.0]},
        "extras": {"asperity_height": "rounded-box-height.png"},
    }
    write_gltf("rounded-box", "rounded-box", positions, normals, texcoords, indices, material)


def box_height(width=384, height=256, tiles=4):
    """Raised rounded tiles in each atlas cell, zero near the cell borders."""
    rows = []
    for y in range(height):
        v = 1.0 - (y + 0.5) / height  # asperity v: image row 0 is the top
        row = []
        for x in range(width):
            u = (x + 0.5) / width
            fu, fv = (u * 3.0) % 1.0, (v * 2.0) % 1.0
            # Face coordinates in [0, 1] inside the gutter.
            a = (fu - GUTTER) / (1.0 - 2.0 * GUTTER)
            b = (fv - GUTTER) / (1.0 - 2.0 * GUTTER)
            h = 0.0
            if 0.08 < a < 0.92 and 0.08 < b < 0.92:
                ta = ((a - 0.08) / 0.84) * tiles
                tb = ((b - 0.08) / 0.84) * tiles
                da = abs((ta % 1.0) - 0.5)
                db = abs((tb % 1.0) - 0.5)
                edge = max(da, db)
                # A tile: flat top, sloped bevel, mortar gap at the border.
                h = max(0.0, min(1.0, (0.45 - edge) / 0.1))
            row.append(int(round(255 * h)))
        rows.append(row)
    write_png_grey(OUT / "rounded-box-height.png", width, height, rows)


# nodes.gltf's transforms (tests/gltf.rs repeats them).
ROOT = {"translation": (0.25, -0.1, 0.0), "rotate_z_deg": 20.0, "scale": 1.5}
ARM = {"translation": (0.2, 0.0, 0.1), "rotate_y_deg": 35.0, "scale": (1.0, 0.6, 0.8)}
MIRROR = {"rotate_x_deg": 15.0, "scale": (-0.9, 0.9, 0.9), "translation": (-0.3, 0.05, 0.0)}


def quat(axis, deg):
    """Unit quaternion (x, y, z, w) for a rotation of deg about axis k."""
    h = math.radians(deg) / 2.0
    q = [0.0, 0.0, 0.0, math.cos(h)]
    q[axis] = math.sin(h)
    return q


def mirror_matrix():
    """Column-major T S R_x of MIRROR."""
    a = math.radians(MIRROR["rotate_x_deg"])
    c, s = math.cos(a), math.sin(a)
    r = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]  # rows
    sc = MIRROR["scale"]
    m = [[sc[i] * r[i][j] for j in range(3)] for i in range(3)]  # S R, rows
    t = MIRROR["translation"]
    cols = []
    for j in range(3):
        cols += [m[0][j], m[1][j], m[2][j], 0.0]
    return cols + [t[0], t[1], t[2], 1.0]


def sphere_band(nu, nv, j0, j1):
    """Rows j0..j1 of sphere()'s grid (radius 1) as one primitive."""
    positions, normals, texcoords, indices = [], [], [], []
    for j in range(j0, j1 + 1):
        v = j / nv
        theta = math.pi * (v - 0.5)
        for i in range(nu + 1):
            u = i / nu
            phi = 2.0 * math.pi * (0.0 if i == nu else u)
            n = (math.cos(theta) * math.sin(phi), math.sin(theta), math.cos(theta) * math.cos(phi))
            if j in (0, nv):
                n = (0.0, 1.0 if j == nv else -1.0, 0.0)
            positions.append(n)
            normals.append(n)
            texcoords.append((u, 1.0 - v))
    row = nu + 1
    for j in range(j0, j1):
        for i in range(nu):
            a, b = (j - j0) * row + i, (j - j0) * row + i + 1
            c, d = (j - j0 + 1) * row + i + 1, (j - j0 + 1) * row + i
            if j != 0:
                indices += [a, b, c]
            if j != nv - 1:
                indices += [a, c, d]
    return positions, normals, texcoords, indices


def quad_grid(n=4):
    positions, normals, texcoords, indices = [], [], [], []
    for j in range(n + 1):
        for i in range(n + 1):
            positions.append((i / n - 0.5, 0.0, 0.5 - j / n))
            normals.append((0.0, 1.0, 0.0))
            texcoords.append((i / n, 1.0 - j / n))
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            indices += [a, a + 1, a + n + 2, a, a + n + 2, a + n + 1]
    return positions, normals, texcoords, indices


def nodes_file(nu=16, nv=8):
    blob = b""
    views, accessors = [], []

    def add(data, target, **accessor):
        nonlocal blob
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target})
        blob += data + b"\x00" * ((-len(data)) % 4)
        accessors.append(dict(bufferView=len(views) - 1, **accessor))
        return len(accessors) - 1

    def primitive(positions, normals, texcoords, indices):
        lo = [min(p[k] for p in positions) for k in range(3)]
        hi = [max(p[k] for p in positions) for k in range(3)]
        n = len(positions)
        pos = add(b"".join(struct.pack("<3f", *p) for p in positions), 34962,
                  componentType=5126, count=n, type="VEC3", min=lo, max=hi)
        nor = add(b"".join(struct.pack("<3f", *q) for q in normals), 34962, componentType=5126, count=n, type="VEC3")
        tex = add(b"".join(struct.pack("<2f", *t) for t in texcoords), 34962, componentType=5126, count=n, type="VEC2")
        idx = add(b"".join(struct.pack("<H", i) for i in indices), 34963,
                  componentType=5123, count=len(indices), type="SCALAR")
        return {"attributes": {"POSITION": pos, "NORMAL": nor, "TEXCOORD_0": tex}, "indices": idx, "mode": 4, "material": 0}

    south = primitive(*sphere_band(nu, nv, 0, nv // 2))
    north = primitive(*sphere_band(nu, nv, nv // 2, nv))
    quad = primitive(*quad_grid())
    doc = {
        "asset": {"version": "2.0", "generator": "asperity scripts/make_gltf.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {
                "name": "root",
                "children": [1, 2],
                "translation": list(ROOT["translation"]),
                "rotation": quat(2, ROOT["rotate_z_deg"]),
                "scale": [ROOT["scale"]] * 3,
            },
            {
                "name": "arm",
                "mesh": 0,
                "translation": list(ARM["translation"]),
                "rotation": quat(1, ARM["rotate_y_deg"]),
                "scale": list(ARM["scale"]),
            },
            {"name": "mirror", "mesh": 0, "matrix": mirror_matrix()},
        ],
        "meshes": [{"name": "pair", "primitives": [south, north]}, {"name": "quad", "primitives": [quad]}],
        "materials": [{"name": "plain", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0]}}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"uri": "nodes.bin", "byteLength": len(blob)}],
    }
    (OUT / "nodes.bin").write_bytes(blob)
    (OUT / "nodes.gltf").write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    sphere()
    rounded_box()
    box_height()
    nodes_file()
    for p in sorted(OUT.iterdir()):
        print(f"{p.relative_to(OUT.parent.parent)}: {p.stat().st_size} bytes")
