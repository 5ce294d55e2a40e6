"""Deforming a mesh through a cage from Python: a subdivided box model in a
box cage; the cage's top face is lifted and turned by the cage solver over
a few frames, the model follows (one pass over the weights for all frames),
and the frames are written as OBJ files with recomputed normals.

    python3 -m venv --system-site-packages venv && venv/bin/pip install ./python
    venv/bin/python examples/python/deform.py [OUT_DIR]
"""
import os
import sys

import numpy as np

import cagedeform as cd

out_dir = sys.argv[1] if len(sys.argv) > 1 else "python_out"
os.makedirs(out_dir, exist_ok=True)

# the cage: a box, 8 vertices, 12 outward triangles
cage_v = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                   [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=np.float64)
cage_t = np.array([[0, 3, 2], [0, 2, 1], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                   [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int32)
# the model: a smaller box, its faces split into a k x k grid (an OBJ written and read back)
k = 16
g = np.linspace(-0.8, 0.8, k + 1)
verts, tris = [], []
for axis in range(3):
    for sign in (-1.0, 1.0):
        base = len(verts)
        for a in g:
            for b in g:
                p = [a, b]
                p.insert(axis, 0.8 * sign)
                verts.append(p)
        for i in range(k):
            for j in range(k):
                q = [base + i * (k + 1) + j, base + (i + 1) * (k + 1) + j]
                tris += [[q[0], q[1], q[1] + 1], [q[0], q[1] + 1, q[0] + 1]]
verts, tris = np.array(verts), np.array(tris, dtype=np.int32)
normal = np.cross(verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]])
inward = np.einsum("ij,ij->i", normal, verts[tris].mean(axis=1)) < 0
tris[inward] = tris[inward][:, [0, 2, 1]]
cd.write_obj(os.path.join(out_dir, "model.obj"), verts, tris)
model = cd.Mesh(os.path.join(out_dir, "model.obj"))

print("cagedeform", cd.__version__, "on", cd.Context().device_name)
cage = cd.Cage(cage_v, cage_t)
binding = cage.bind(model.vertices)          # mean value coordinates of every model vertex
top = [4, 5, 6, 7]
solver = cd.Solver(cage, top, exact=True)     # the bottom face follows by least squares
frames = []
for f in range(4):
    a = 0.25 * f
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    targets = cage_v[top] @ rot.T + [0, 0, 0.4 * f]
    frames.append(solver.solve(targets))
frames = np.stack(frames)                     # (4, 8, 3)
moved = binding.evaluate(frames)              # (4, n, 3) float32, one pass over the weights
for f, positions in enumerate(moved):
    path = os.path.join(out_dir, "frame_%d.obj" % f)
    model.save(path, positions=positions.astype(np.float64))
    print("frame %d: top of the model at z = %.4f, %s" % (f, positions[:, 2].max(), path))
try:
    binding.evaluate(frames[:, :7])           # a cage of the wrong size: a clear ValueError
except ValueError as e:
    print("refused as expected:", e)
