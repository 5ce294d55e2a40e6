/* Mean value coordinates bind (Ju, Schaefer & Warren 2005), mean-vector form.
 *
 * One work-item binds one tile of 16 points held as a 16-wide vector, so
 * the arithmetic is explicit SIMD on CPU devices (PoCL does not vectorise a
 * scalar per-point loop with scattered read-modify-writes) and plain vector
 * code elsewhere.  Weights are stored tiled: W[(tile * cage_vertices + v)]
 * is the 16-vector of weight v for the tile's points.
 *
 * Pairs where single precision cancels (the point near the triangle's
 * plane, which includes every point on the cage) are left out and listed in
 * `hard`; the host adds them with the double/quad reference, then
 * mvc_normalize divides by the sums.  Built with -DCD_DOUBLE=1 for double. */
#ifndef CD_DOUBLE
#define CD_DOUBLE 0
#endif
#if CD_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double16 realv;
typedef long16 maskv;
#else
typedef float real;
typedef float16 realv;
typedef int16 maskv;
#endif

#define CD_TILE 16

#if CD_DOUBLE
#define angle(s, d) atan2(s, d)
#else
/* atan2(s, d) for s >= 0 with one division and a Cephes atanf polynomial
 * (relative error ~1e-7, also for tiny angles): PoCL's vector atan2 is
 * several times slower and the bind is bound by it. */
inline realv angle(const realv s, const realv d)
{
    const realv ad = fabs(d);
    const realv lo = fmin(ad, s), hi = fmax(ad, s);
    const maskv reduce = isgreater(lo, hi * (real)0.41421356237f); /* ratio > tan(pi/8) */
    const realv t = select(lo, lo - hi, reduce) / select(hi, lo + hi, reduce);
    const realv z = t * t;
    realv r = mad(mad(mad(mad((real)8.05374449538e-2f, z, (real)-1.38776856032e-1f), z,
                          (real)1.99777106478e-1f), z, (real)-3.33329491539e-1f) * z, t, t);
    r = select(r, r + (real)0.78539816339744831f, reduce);
    r = select(r, (real)1.5707963267948966f - r, isgreater(s, ad));
    return select(r, (real)3.1415926535897931f - r, isless(d, (real)0));
}
#endif
/* Per-triangle record: p0 p1 p2 (9), edges p1-p0 p2-p1 p0-p2 (9), normal (3),
 * |normal|^2 * tau^2 (1): 22 reals. */
#define CD_TRI_STRIDE 22

__kernel void mvc_bind(__global const real *points,  /* tiles: x[16] y[16] z[16] */
                       __global const real *tris, __global const int *tri_vertices,
                       const int triangle_count, const int vertex_count,
                       __global realv *weights, const int tile_offset,
                       volatile __global int *hard_count, __global int2 *hard, const int hard_capacity,
                       __global int *point_flags, const real near_vertex2)
{
    const int tile = tile_offset + (int)get_global_id(0);
    __global const real *pt = points + (size_t)tile * 3 * CD_TILE;
    const realv x = vload16(0, pt), y = vload16(1, pt), z = vload16(2, pt);
    __global realv *w = weights + (size_t)tile * vertex_count;
    for (int v = 0; v < vertex_count; v++) w[v] = (realv)(0);

    for (int t = 0; t < triangle_count; t++) {
        __global const real *T = tris + (size_t)t * CD_TRI_STRIDE;
        const realv ax0 = T[0] - x, ay0 = T[1] - y, az0 = T[2] - z;
        const realv ax1 = T[3] - x, ay1 = T[4] - y, az1 = T[5] - z;
        const realv ax2 = T[6] - x, ay2 = T[7] - y, az2 = T[8] - z;
        /* c_k = a_k x e_k (= a_k x a_{k+1}, without cancellation) */
        const realv cx0 = ay0 * T[11] - az0 * T[10], cy0 = az0 * T[9] - ax0 * T[11], cz0 = ax0 * T[10] - ay0 * T[9];
        const realv cx1 = ay1 * T[14] - az1 * T[13], cy1 = az1 * T[12] - ax1 * T[14], cz1 = ax1 * T[13] - ay1 * T[12];
        const realv cx2 = ay2 * T[17] - az2 * T[16], cy2 = az2 * T[15] - ax2 * T[17], cz2 = ax2 * T[16] - ay2 * T[15];
        const realv s0 = sqrt(cx0 * cx0 + cy0 * cy0 + cz0 * cz0);
        const realv s1 = sqrt(cx1 * cx1 + cy1 * cy1 + cz1 * cz1);
        const realv s2 = sqrt(cx2 * cx2 + cy2 * cy2 + cz2 * cz2);
        const realv d01 = ax0 * ax1 + ay0 * ay1 + az0 * az1;
        const realv d12 = ax1 * ax2 + ay1 * ay2 + az1 * az2;
        const realv d20 = ax2 * ax0 + ay2 * ay0 + az2 * az0;
        /* -theta_k / (2 |c_k|); pairs with |c_k| = 0 are hard (below) */
        const realv g0 = angle(s0, d01) / (-2 * s0);
        const realv g1 = angle(s1, d12) / (-2 * s1);
        const realv g2 = angle(s2, d20) / (-2 * s2);
        const realv mx = g0 * cx0 + g1 * cx1 + g2 * cx2;
        const realv my = g0 * cy0 + g1 * cy1 + g2 * cy2;
        const realv mz = g0 * cz0 + g1 * cz1 + g2 * cz2;
        const realv det = ax0 * T[18] + ay0 * T[19] + az0 * T[20];
        /* elevation test: det^2 <= tau^2 |N|^2 min_k |a_k|^2 */
        const realv r2 = fmin(fmin(ax0 * ax0 + ay0 * ay0 + az0 * az0, ax1 * ax1 + ay1 * ay1 + az1 * az1),
                              ax2 * ax2 + ay2 * ay2 + az2 * az2);
        const realv inv = 1 / det;
        realv w0 = (mx * cx1 + my * cy1 + mz * cz1) * inv;
        realv w1 = (mx * cx2 + my * cy2 + mz * cz2) * inv;
        realv w2 = (mx * cx0 + my * cy0 + mz * cz0) * inv;
        /* hard: near the plane (this includes every point on the triangle), at
         * or near a vertex (r2 below near_vertex2: within the near-surface
         * distance, where the elevation test passes along the vertex's normal),
         * or anything that did not come out finite */
        const maskv is_hard = isless(det * det, T[21] * r2) | (det == 0) | (r2 == 0) | isless(r2, near_vertex2) |
                              isnotequal(w0 + w1 + w2, w0 + w1 + w2) | isinf(w0 + w1 + w2);
        if (any(is_hard)) {
            w0 = select(w0, (realv)(0), is_hard);
            w1 = select(w1, (realv)(0), is_hard);
            w2 = select(w2, (realv)(0), is_hard);
            real flags[CD_TILE];
            vstore16(select((realv)(0), (realv)(1), is_hard), 0, flags);
            for (int l = 0; l < CD_TILE; l++) {
                if (flags[l] == 0) continue;
                const int point = tile * CD_TILE + l;
                const int slot = atomic_inc(hard_count);
                if (slot < hard_capacity)
                    hard[slot] = (int2)(point, t);
                else
                    point_flags[point] = 1; /* list full: host recomputes the whole point */
            }
        }
        const int v0 = tri_vertices[3 * t], v1 = tri_vertices[3 * t + 1], v2 = tri_vertices[3 * t + 2];
        w[v0] += w0;
        w[v1] += w1;
        w[v2] += w2;
    }
}

/* Divides every weight by its point's sum; points whose flag is 2 were
 * computed (normalised) on the host and are left alone.  Where the sum
 * cancels (sum |w| > CD_CANCEL_RATIO |sum w|: points outside the cage)
 * single precision has lost too much: flag 4 asks the host to recompute.  The
 * sign of the sum tells the side of the cage (src/bind/outside.c; these
 * weights carry the mean vector's -1/2, so the sum is negative inside):
 * where it is beyond doubt (8 |sum w| >= sum |w|) a positive sum is
 * flagged 8 (outside), a negative one left 0 (inside); the other points get
 * 16 (side unknown) unless flagged 4. */
/* sum |w| > CD_CANCEL_RATIO |sum w| (normalised: sum |w| > 2, points outside
 * the cage, some a few triangle sizes out): the float sum has lost about
 * that ratio squared of its digits, 8.6e-6 of the weights at a ratio of 2
 * and 1.6e-3 at 16 (the limit this was) against an independent quad
 * evaluation; such points are recomputed in double.  Points inside
 * published cages reach 1.64 (cactus). src/host/host.h has the same. */
#define CD_CANCEL_RATIO 2
__kernel void mvc_normalize(__global realv *weights, const int vertex_count, __global int *point_flags)
{
    const int tile = (int)get_global_id(0);
    __global realv *w = weights + (size_t)tile * vertex_count;
    realv sum = (realv)(0), asum = (realv)(0);
    for (int v = 0; v < vertex_count; v++) {
        sum += w[v];
        asum += fabs(w[v]);
    }
    real scale[CD_TILE], lost[CD_TILE], side[CD_TILE];
    vstore16(1 / sum, 0, scale);
    vstore16(select((realv)(0), (realv)(1), isgreater(asum, (real)CD_CANCEL_RATIO * fabs(sum))), 0, lost);
    const maskv sure = isgreaterequal((real)8 * fabs(sum), asum) & isgreater(asum, (real)0);
    vstore16(select((realv)(16), select((realv)(0), (realv)(8), isgreater(sum, (real)0)), sure), 0, side);
    for (int l = 0; l < CD_TILE; l++) {
        __global int *flag = point_flags + tile * CD_TILE + l;
        if (*flag == 2) scale[l] = 1;
#if !CD_DOUBLE
        else if (lost[l] != 0) *flag = side[l] == 16 ? 4 : side[l] == 8 ? 12 : 5; /* with the side, if sure */
#endif
        else *flag = (int)side[l];
    }
    const realv s = vload16(0, scale);
    for (int v = 0; v < vertex_count; v++) w[v] *= s;
}

/* Generalised winding number (sum of solid angles / 4 pi) per point. */
__kernel void cage_winding(__global const real *points, __global const real *tris,
                           const int triangle_count, __global real *winding)
{
    const int tile = (int)get_global_id(0);
    __global const real *pt = points + (size_t)tile * 3 * CD_TILE;
    const realv x = vload16(0, pt), y = vload16(1, pt), z = vload16(2, pt);
    realv total = (realv)(0);
    for (int t = 0; t < triangle_count; t++) {
        __global const real *T = tris + (size_t)t * CD_TRI_STRIDE;
        const realv ax0 = T[0] - x, ay0 = T[1] - y, az0 = T[2] - z;
        const realv ax1 = T[3] - x, ay1 = T[4] - y, az1 = T[5] - z;
        const realv ax2 = T[6] - x, ay2 = T[7] - y, az2 = T[8] - z;
        const realv l0 = sqrt(ax0 * ax0 + ay0 * ay0 + az0 * az0);
        const realv l1 = sqrt(ax1 * ax1 + ay1 * ay1 + az1 * az1);
        const realv l2 = sqrt(ax2 * ax2 + ay2 * ay2 + az2 * az2);
        const realv det = ax0 * T[18] + ay0 * T[19] + az0 * T[20];
        const realv den = l0 * l1 * l2 + (ax0 * ax1 + ay0 * ay1 + az0 * az1) * l2 +
                          (ax1 * ax2 + ay1 * ay2 + az1 * az2) * l0 + (ax2 * ax0 + ay2 * ay0 + az2 * az0) * l1;
        total += atan2(det, den);
    }
    vstore16(total * (real)(0.15915494309189535), tile, winding); /* 2 / (4 pi) */
}
