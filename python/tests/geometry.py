"""Generated test geometry: a box cage, points inside it, a twisted pose."""
import numpy as np

BOX_TRIANGLES = np.array([[0, 3, 2], [0, 2, 1], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                          [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int32)


def box(sx=1.0, sy=1.0, sz=2.0):
    return np.array([[-sx, -sy, -sz], [sx, -sy, -sz], [sx, sy, -sz], [-sx, sy, -sz],
                     [-sx, -sy, sz], [sx, -sy, sz], [sx, sy, sz], [-sx, sy, sz]], dtype=np.float64)


def inner_points(n, seed=1, extent=(0.8, 0.8, 1.7)):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(n, 3)) * np.array(extent)


def grid_mesh(k=12, extent=(0.8, 0.8, 1.7)):
    """A closed box surface made of a k x k grid per face: (vertices, triangles)."""
    verts, tris = [], []
    ex = np.array(extent)
    for axis in range(3):
        for sign in (-1, 1):
            base = len(verts)
            u, w = [a for a in range(3) if a != axis]
            for i in range(k + 1):
                for j in range(k + 1):
                    p = np.zeros(3)
                    p[axis] = sign
                    p[u] = -1 + 2 * i / k
                    p[w] = -1 + 2 * j / k
                    verts.append(p * ex)
            for i in range(k):
                for j in range(k):
                    a, b = base + i * (k + 1) + j, base + (i + 1) * (k + 1) + j
                    tris.append([a, b, b + 1] if sign > 0 else [a, b + 1, b])
                    tris.append([a, b + 1, a + 1] if sign > 0 else [a, a + 1, b + 1])
    v, t = np.array(verts), np.array(tris, dtype=np.int32)
    # outward: the box is convex, so each triangle's normal points away from the centre
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    inward = np.einsum("ij,ij->i", n, v[t].mean(axis=1)) < 0
    t[inward] = t[inward][:, [0, 2, 1]]
    return v, t


def twisted(cage, angle=0.6):
    """Rotates each vertex about z by angle * z / max|z| and lifts the top."""
    out = cage.copy()
    zmax = np.abs(cage[:, 2]).max()
    for i, (x, y, z) in enumerate(cage):
        a = angle * z / zmax
        out[i] = [np.cos(a) * x - np.sin(a) * y, np.sin(a) * x + np.cos(a) * y, z + 0.3 * max(z, 0)]
    return out
