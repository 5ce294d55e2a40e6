"""Writes the seed corpus of fuzz_handle_bindfile (fuzz/corpus/handle_bindfile/):
small handle-space bind files (format version 2) made with the library
through the Python package, one rewritten in the general layout (9 fields
per handle), and one weights file (version 1) for the kind checks.

    CAGEDEFORM_LIBRARY=build/libcagedeform.so.0.2.0 PYTHONPATH=python \\
        python3 fuzz/make_handle_seeds.py fuzz/corpus/handle_bindfile
"""
import hashlib
import os
import struct
import sys
import tempfile

import numpy as np

import cagedeform as cd

BOX_TRIANGLES = np.array([[0, 3, 2], [0, 2, 1], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                          [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int32)
BOX = np.array([[-1, -1, -2], [1, -1, -2], [1, 1, -2], [-1, 1, -2],
                [-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2]], dtype=np.float64)


def checksum(payload):
    h = 0xcbf29ce484222325
    for i in range(0, len(payload), 8):
        w = int.from_bytes(payload[i:i + 8].ljust(8, b"\0"), "little")
        h = ((h ^ w) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def general_layout(data):
    """The same binding with its separable responses written as 9 fields per handle."""
    n, m, t = struct.unpack_from("<qii", data, 16)
    f, = struct.unpack_from("<q", data, 32)
    h, layout = struct.unpack_from("<ii", data, 56)
    assert layout == 1
    head = 64 + 24 * m + 12 * t + 24 * n + 12 * f + 4 * h + 16 + 24 * n
    r = np.frombuffer(data, dtype="<f4", count=n * h, offset=head).reshape(n, h)
    g = np.zeros((n, h, 3, 3), dtype="<f4")  # handle j, its coordinate a, the moved coordinate c
    for a in range(3):
        g[:, :, a, a] = r
    body = bytearray(data[64:head] + g.tobytes())
    body += b"\0" * (-len(body) % 8)
    header = bytearray(data[:64])
    struct.pack_into("<QQ", header, 40, len(body), checksum(bytes(body)))
    struct.pack_into("<i", header, 60, 2)
    return bytes(header + body)


def main(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    ctx = cd.Context(backend="reference")
    cage = cd.Cage(BOX, BOX_TRIANGLES, context=ctx)
    rng = np.random.default_rng(13)
    inside = rng.uniform(-0.9, 0.9, size=(20, 3)) * [1, 1, 2]
    seeds = []
    with tempfile.TemporaryDirectory() as tmp:
        def handle_file(points, handles, triangles=None, **options):
            hb = cd.HandleBinding(cage, points, handles, context=ctx, **options)
            if triangles is not None:
                hb.triangles = triangles
            path = os.path.join(tmp, "h.cgb")
            hb.save(path, context=ctx)
            with open(path, "rb") as fh:
                return fh.read()

        seeds.append(handle_file(inside[:1], [6]))
        on_vertices = np.vstack([BOX[[0, 6]], inside[:5]])
        seeds.append(handle_file(on_vertices, [4, 5, 6, 7], triangles=[[0, 1, 2], [2, 3, 4]], laplacian="cotan",
                                 exact=True))
        seeds.append(handle_file(inside, [0, 6], weight=2.5))
        seeds.append(general_layout(seeds[0]))
        seeds.append(general_layout(seeds[2]))
        path = os.path.join(tmp, "w.cgb")
        cage.bind(inside[:3], context=ctx).save(path, context=ctx)
        with open(path, "rb") as fh:
            seeds.append(fh.read())
    for data in seeds:
        name = hashlib.sha1(data).hexdigest()
        with open(os.path.join(out_dir, name), "wb") as fh:
            fh.write(data)
        print("%s %d bytes" % (name, len(data)))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fuzz/corpus/handle_bindfile")
