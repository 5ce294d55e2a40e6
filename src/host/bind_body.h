/* The body of the host MVC bind kernel (bind_kernel.c), included once per
 * ISA with the vector operations defined as macros:
 *   VF, VM (float vector, lane mask), LANES, NAME(x) (the variant's names),
 *   B(p) (broadcast *p), C(k) (constant), LOAD, STORE, ADD, SUB, MUL,
 *   FMADD(a,b,c) = a*b+c, FMSUB(a,b,c) = a*b-c, FNMADD(a,b,c) = c-a*b, MIN, MAX, ABS,
 *   DIV, SQRT, RSQRT (an approximation of RSQRT_BITS >= 11 bits), LT, GT, EQ, NLT_INF (not
 *   below +inf: NaN or inf), MOR, BLEND(m, f, t) (t where m), BITS(m) (lane l -> bit l),
 *   XOR (bitwise), ANDNOT_MASK(a, b) (lanes of b not in a).
 * It is kernels/mvc.cl's mvc_bind, pair for pair: the same formula (mean
 * vector), the same hard pairs (see triangle_weights), with the angle's
 * square root and division replaced by one reciprocal square root refined
 * by a Newton step (relative error ~2 ulp instead of 0.5; the tests' float
 * tolerance is 1e-5), an arctangent polynomial as accurate as the kernel's
 * Cephes one that needs no second reduction, and one true division (1/det,
 * which decides NaN and inf as the kernel does).  Per chunk of the plan
 * (bind_plan.h) it runs in three passes: each distinct vertex's a = p - x
 * and |a|^2 into a slot, each distinct edge's c = a x e and theta / |c|
 * into a slot, then each triangle's weights from its corners' and edges'
 * slots, so an edge shared by two triangles costs one angle. */

/* The same with true divisions and square roots (lanes where some |c_k|^2
 * is below FLT_MIN, where rsqrt would flush): g_k = theta_k / s_k. */
ATTR static inline VF NAME(angle_exact)(VF s, VF d)
{
    const VF ad = ABS(d);
    const VF lo = MIN(ad, s), hi = MAX(ad, s);
    const VM reduce = GT(lo, MUL(hi, C(0.41421356237f)));
    const VF t = DIV(BLEND(reduce, lo, SUB(lo, hi)), BLEND(reduce, hi, ADD(lo, hi))), z = MUL(t, t);
    VF p = FMADD(FMADD(FMADD(C(8.05374449538e-2f), z, C(-1.38776856032e-1f)), z, C(1.99777106478e-1f)), z,
                 C(-3.33329491539e-1f));
    p = FMADD(MUL(p, z), t, t);
    p = BLEND(reduce, p, ADD(p, C(0.78539816339744831f)));
    p = BLEND(GT(s, ad), p, SUB(C(1.5707963267948966f), p));
    return BLEND(LT(d, C(0.0f)), p, SUB(C(3.1415926535897931f), p));
}

/* Slot rows (CD_TILE lanes each): a vertex's a = p - x (3) and |a|^2; an
 * edge's c = a x e (3) and theta / |c|; and the rows of an edge
 * while its angle is worked out (a group of EDGE_GROUP edges at a time). */
#ifndef CD_BIND_BODY_ONCE /* the ISA-independent part, once per file */
#define CD_BIND_BODY_ONCE
#ifdef CD_MCA_MARKERS /* llvm-mca regions for tuning (never in the build) */
#define MCA_BEGIN(name) __asm__ volatile("# LLVM-MCA-BEGIN " name)
#define MCA_END(name) __asm__ volatile("# LLVM-MCA-END " name)
#else
#define MCA_BEGIN(name) (void)0
#define MCA_END(name) (void)0
#endif
enum { SLOT_AX, SLOT_AY, SLOT_AZ, SLOT_R2 };
enum { SLOT_CX, SLOT_CY, SLOT_CZ, SLOT_Q };
enum { X_S2, X_D, X_Z, X_Y, X_ROWS };
#define EDGE_GROUP 8
#define TRI_GROUP 8
#endif

/* Pass 1, the chunk's vertex records v0 .. v1-1 for the tile's points pt
 * (x[], y[], z[] CD_TILE apart): the kernel's a = p - x and |a|^2 with its
 * float operations in its order (so the near test is the kernel's, bit
 * for bit). */
ATTR static void NAME(vertex_pass)(const cd_host_bind_plan *plan, int32_t v0, int32_t v1, const float *restrict pt,
                                   float *restrict slots)
{
    for (int32_t v = v0; v < v1; v++) {
        const cd_host_vertex *V = plan->vertices + v;
        float *restrict A = slots + V->slot;
        const VF px = B(V->p), py = B(V->p + 1), pz = B(V->p + 2);
#pragma GCC unroll 2
        for (int h = 0; h < CD_TILE; h += LANES) {
            const float *p = pt + h;
            const VF ax = SUB(px, LOAD(p)), ay = SUB(py, LOAD(p + CD_TILE)), az = SUB(pz, LOAD(p + 2 * CD_TILE));
            STORE(A + SLOT_AX * CD_TILE + h, ax);
            STORE(A + SLOT_AY * CD_TILE + h, ay);
            STORE(A + SLOT_AZ * CD_TILE + h, az);
            STORE(A + SLOT_R2 * CD_TILE + h, FMADD(ax, ax, FMADD(ay, ay, MUL(az, az))));
        }
    }
}

/* Pass 2, step 1, one edge record E from its two vertex slots into its
 * slot and rows X: c = a x e, |c|^2 and d = a . b, as the kernel's.
 * Returns the lanes with |c|^2 below FLT_MIN (rsqrt flushes them): those
 * take edge_redo. */
ATTR static inline unsigned NAME(edge_geometry)(const cd_host_edge *E, float *restrict slots,
                                                float (*restrict X)[CD_TILE])
{
    const float *A = slots + E->a, *Bv = slots + E->b;
    float *restrict S = slots + E->slot;
    const VF ex = B(E->e), ey = B(E->e + 1), ez = B(E->e + 2);
    unsigned tiny = 0;
#define ROW(P, r) LOAD(P + (r)*CD_TILE + h)
#pragma GCC unroll 2
    for (int h = 0; h < CD_TILE; h += LANES) {
        const VF ax = ROW(A, SLOT_AX), ay = ROW(A, SLOT_AY), az = ROW(A, SLOT_AZ);
        STORE(X[X_D] + h, FMADD(ax, ROW(Bv, SLOT_AX), FMADD(ay, ROW(Bv, SLOT_AY), MUL(az, ROW(Bv, SLOT_AZ)))));
        const VF cx = FMSUB(ay, ez, MUL(az, ey));
        const VF cy = FMSUB(az, ex, MUL(ax, ez));
        const VF cz = FMSUB(ax, ey, MUL(ay, ex));
        STORE(S + SLOT_CX * CD_TILE + h, cx);
        STORE(S + SLOT_CY * CD_TILE + h, cy);
        STORE(S + SLOT_CZ * CD_TILE + h, cz);
        const VF s2 = FMADD(cx, cx, FMADD(cy, cy, MUL(cz, cz)));
        STORE(X[X_S2] + h, s2);
        tiny |= BITS(LT(s2, C(1.17549435e-38f)));
    }
#undef ROW
    return tiny;
}

/* 1/sqrt(x) for normal x: the approximation y refined with r = 1 - x y^2.
 * A Newton step, y (1 + r/2), leaves 3r^2/8: 1e-8 after rsqrt14's 14 bits,
 * but up to 2e-7 (2-3 ulp) after rsqrtps' 12, which on AMD Zen 3's table put
 * the weights at a face's plane at 1.0e-5 (the tests' tolerance); there the
 * second-order step y (1 + r/2 + 3r^2/8) (~1 ulp, one more FMA). */
ATTR static inline VF NAME(rsqrt_refined)(VF x)
{
    const VF y = RSQRT(x);
#if RSQRT_BITS >= 14
    return MUL(MUL(C(0.5f), y), FNMADD(MUL(x, y), y, C(3.0f)));
#else
    const VF r = FNMADD(MUL(x, y), y, C(1.0f));
    return FMADD(MUL(y, r), FMADD(C(0.375f), r, C(0.5f)), y);
#endif
}

/* Step 2 of theta / |c| for theta = atan2(|c|, d), reduced to atan(lo /
 * hi) with lo = min(|c|, |d|), hi = max(|c|, |d|): d^2 and |c|^2 stay below
 * 2e38 < FLT_MAX while coordinates stay below the dispatch's 1e9
 * (CD_HOST_BIND_MAX_COORDINATE; these squares are what bound it); y = 1/hi
 * by rsqrt of hi^2 >= FLT_MIN and a
 * Newton step, z = (lo / hi)^2 = lo^2 y^2.  Squares only: |c| itself is not
 * needed (one reciprocal square root an edge instead of a square root and a
 * division).  The steps are separate loops over a group of edges so that
 * the out-of-order core overlaps their short chains. */
ATTR static inline void NAME(edge_reduce)(float (*restrict X)[CD_TILE], int off)
{
    const VF s2 = LOAD(X[X_S2] + off), d = LOAD(X[X_D] + off), d2 = MUL(d, d);
    const VF h2 = MAX(d2, s2), l2 = MIN(d2, s2);
    const VF y = NAME(rsqrt_refined)(h2);
    STORE(X[X_Y] + off, y);
    STORE(X[X_Z] + off, MUL(MUL(l2, y), y));
}

/* Step 3: atan(t) = t P(t^2) on [0, 1] (a minimax polynomial of degree 7
 * in t^2, relative error 1e-7 as the kernel's Cephes atanf) and theta /
 * |c| into the slot: for |c| <= d, theta = |c| P / d, so theta / |c| = P y
 * (no 1/|c|, whose error would otherwise enter twice: far points and points
 * near a face's plane); for |c| > |d|, theta = pi/2 - (d / |c|) P, times y
 * = 1/|c|; for |c| <= -d (the edge seen under more than 3 pi/4, rare),
 * theta / |c| = pi / |c| - P y with 1/|c| worked out for those vectors. */
ATTR static inline void NAME(edge_finish)(float (*restrict X)[CD_TILE], float *restrict S, int off)
{
    const VF z = LOAD(X[X_Z] + off), y = LOAD(X[X_Y] + off), d = LOAD(X[X_D] + off), s2 = LOAD(X[X_S2] + off);
    VF p = FMADD(C(-4.6932548915e-03f), z, C(2.4252333399e-02f));
    p = FMADD(FMADD(FMADD(p, z, C(-5.9486304324e-02f)), z, C(9.9142873857e-02f)), z, C(-1.4019479304e-01f));
    p = FMADD(FMADD(FMADD(p, z, C(1.9969723711e-01f)), z, C(-3.3331990745e-01f)), z, C(9.9999990100e-01f));
    const VM wide = GT(s2, MUL(d, d));
    const VF py = MUL(p, y), theta_wide = FNMADD(MUL(d, y), p, C(1.5707963267948966f));
    VF q = BLEND(wide, py, MUL(theta_wide, y));
    const VM behind = ANDNOT_MASK(wide, LT(d, C(0.0f)));
    if (__builtin_expect(BITS(behind) != 0, 0)) {
        q = BLEND(behind, q, FMSUB(C(3.1415926535897931f), NAME(rsqrt_refined)(s2), py));
    }
    STORE(S + SLOT_Q * CD_TILE + off, q);
}

/* theta / |c| with true square roots and divisions (the kernel's
 * arithmetic), for the rare vectors with some |c|^2 below FLT_MIN. */
ATTR static inline void NAME(edge_redo)(float (*restrict X)[CD_TILE], float *restrict S, int off)
{
    const VF s = SQRT(LOAD(X[X_S2] + off));
    STORE(S + SLOT_Q * CD_TILE + off, DIV(NAME(angle_exact)(s, LOAD(X[X_D] + off)), s));
}

/* Pass 2 over the chunk's edge records e0 .. e1-1, EDGE_GROUP edges at a
 * time, step by step. */
ATTR static void NAME(edge_pass)(const cd_host_bind_plan *plan, int32_t e0, int32_t e1, float *restrict slots)
{
    const cd_host_edge *edges = plan->edges;
    float X[EDGE_GROUP * X_ROWS][CD_TILE] __attribute__((aligned(64)));
    for (int32_t g = e0; g < e1; g += EDGE_GROUP) {
        const int n = e1 - g < EDGE_GROUP ? (int)(e1 - g) : EDGE_GROUP;
        unsigned tiny = 0;
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("geometry");
            tiny |= NAME(edge_geometry)(edges + g + i, slots, X + X_ROWS * i);
            MCA_END("geometry");
        }
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("reduce");
#pragma GCC unroll 2
            for (int h = 0; h < CD_TILE; h += LANES) NAME(edge_reduce)(X + X_ROWS * i, h);
            MCA_END("reduce");
        }
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("finish");
            float *S = slots + edges[g + i].slot;
#pragma GCC unroll 2
            for (int h = 0; h < CD_TILE; h += LANES) NAME(edge_finish)(X + X_ROWS * i, S, h);
            MCA_END("finish");
        }
        if (__builtin_expect(tiny != 0, 0))
            for (int i = 0; i < n; i++)
                for (int h = 0; h < CD_TILE; h += LANES) {
                    const VF s2 = LOAD(X[X_ROWS * i + X_S2] + h);
                    if (BITS(LT(s2, C(1.17549435e-38f)))) NAME(edge_redo)(X + X_ROWS * i, slots + edges[g + i].slot, h);
                }
    }
}

/* Pass 3, step 1, triangle R: det = a_0 . N, set to 0 for near pairs
 * (det^2 < tau^2 |N|^2 min_k |a_k|^2, det == 0, min_k |a_k|^2 == 0 or below
 * near_vertex2: the kernel's elevation and near-vertex tests), which makes
 * their weights non-finite; -1/2 / det (the mean vector's -1/2 folded in)
 * into inv. */
ATTR static inline void NAME(triangle_det)(const cd_host_tri *R, const float *restrict slots, VF near_vertex2,
                                           float *restrict inv)
{
    const float *A0 = slots + R->vslot[0], *A1 = slots + R->vslot[1], *A2 = slots + R->vslot[2];
    const VF nx = B(R->normal), ny = B(R->normal + 1), nz = B(R->normal + 2), near2 = B(&R->near2);
#define ROW(S, r) LOAD(S + (r)*CD_TILE + h)
#pragma GCC unroll 2
    for (int h = 0; h < CD_TILE; h += LANES) {
        VF det = FMADD(ROW(A0, SLOT_AX), nx, FMADD(ROW(A0, SLOT_AY), ny, MUL(ROW(A0, SLOT_AZ), nz)));
        const VF r2 = MIN(MIN(ROW(A0, SLOT_R2), ROW(A1, SLOT_R2)), ROW(A2, SLOT_R2));
        const VM near = MOR(MOR(LT(MUL(det, det), MUL(near2, r2)), EQ(det, C(0.0f))),
                            MOR(EQ(r2, C(0.0f)), LT(r2, near_vertex2)));
        det = BLEND(near, det, C(0.0f));
        STORE(inv + h, DIV(C(-0.5f), det));
    }
#undef ROW
}

/* Step 2, triangle R from its edges' slots (signs flip the edges it runs
 * backwards) and inv, added to the tile's weight row w: the mean vector m
 * = sum_k theta_k / |c_k| c_k and the weights w_j = m . c_{j+1} / det
 * (unnormalised, as the kernel's); hard lanes (w0 + w1 + w2 not finite,
 * near pairs included) are left out and listed. */
ATTR static inline void NAME(triangle_weights)(const cd_host_bind_job *job, host_pairs *list, int64_t tile, int32_t t,
                                               const cd_host_tri *R, const float *restrict slots,
                                               const float *restrict inv_row, float *w)
{
    const float *S0 = slots + R->slot[0], *S1 = slots + R->slot[1], *S2 = slots + R->slot[2];
    float *W0 = w + R->row[0], *W1 = w + R->row[1], *W2 = w + R->row[2];
    const VF g0 = B(R->sign), g1 = B(R->sign + 1), g2 = B(R->sign + 2);
#define ROW(S, r) LOAD(S + (r)*CD_TILE + h)
#pragma GCC unroll 2
    for (int h = 0; h < CD_TILE; h += LANES) {
        const VF q0 = XOR(ROW(S0, SLOT_Q), g0), q1 = XOR(ROW(S1, SLOT_Q), g1), q2 = XOR(ROW(S2, SLOT_Q), g2);
        const VF mx = FMADD(q0, ROW(S0, SLOT_CX), FMADD(q1, ROW(S1, SLOT_CX), MUL(q2, ROW(S2, SLOT_CX))));
        const VF my = FMADD(q0, ROW(S0, SLOT_CY), FMADD(q1, ROW(S1, SLOT_CY), MUL(q2, ROW(S2, SLOT_CY))));
        const VF mz = FMADD(q0, ROW(S0, SLOT_CZ), FMADD(q1, ROW(S1, SLOT_CZ), MUL(q2, ROW(S2, SLOT_CZ))));
        const VF inv = LOAD(inv_row + h);
#define DOT_C(S) FMADD(mx, ROW(S, SLOT_CX), FMADD(my, ROW(S, SLOT_CY), MUL(mz, ROW(S, SLOT_CZ))))
        VF w0 = MUL(DOT_C(S1), XOR(inv, g1)), w1 = MUL(DOT_C(S2), XOR(inv, g2)), w2 = MUL(DOT_C(S0), XOR(inv, g0));
#undef DOT_C
        const VM hard = NLT_INF(ABS(ADD(ADD(w0, w1), w2)));
        const unsigned bits = BITS(hard);
        if (__builtin_expect(bits != 0, 0)) {
            host_pairs_add(job, list, tile * CD_TILE + h, bits, t);
            w0 = BLEND(hard, w0, C(0.0f));
            w1 = BLEND(hard, w1, C(0.0f));
            w2 = BLEND(hard, w2, C(0.0f));
        }
        STORE(W0 + h, ADD(LOAD(W0 + h), w0));
        STORE(W1 + h, ADD(LOAD(W1 + h), w1));
        STORE(W2 + h, ADD(LOAD(W2 + h), w2));
    }
#undef ROW
}

/* Pass 3 over the chunk's triangles t0 .. t1-1, TRI_GROUP at a time, step
 * by step (as the edges: two short chains overlap where one long one
 * waited for its division).  next: the next tile's weight row (NULL: none),
 * whose lines (one a cage vertex) are asked for in exclusive state while
 * this tile computes, spread over the cage's `triangles` (see bind_tile). */
ATTR static void NAME(triangle_pass)(const cd_host_bind_job *job, host_pairs *list, int64_t tile, int32_t t0,
                                     int32_t t1, const float *restrict slots, float *w, float *next, int32_t triangles)
{
    const cd_host_tri *tris = job->plan->tris;
    const VF near_vertex2 = B(&job->near_vertex2);
    float inv[TRI_GROUP][CD_TILE] __attribute__((aligned(64)));
    for (int32_t g = t0; g < t1; g += TRI_GROUP) {
        const int n = t1 - g < TRI_GROUP ? (int)(t1 - g) : TRI_GROUP;
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("det");
            NAME(triangle_det)(tris + g + i, slots, near_vertex2, inv[i]);
            MCA_END("det");
        }
        if (next) /* this group's share of the next row's lines, spread evenly over the tile's triangles */
            for (int64_t line = (int64_t)g * job->vertex_count / triangles,
                         end = (int64_t)(g + n) * job->vertex_count / triangles;
                 line < end; line++)
                __builtin_prefetch(next + line * CD_TILE, 1, 3);
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("weights");
            NAME(triangle_weights)(job, list, tile, g + i, tris + g + i, slots, inv[i], w);
            MCA_END("weights");
        }
    }
}

/* One tile of CD_TILE points against every triangle, chunk by chunk: the
 * tile's weight row (vertex_count x CD_TILE floats) zeroed and accumulated,
 * hard pairs appended to the thread's list (per point in triangle order, as
 * the kernel lists them within a tile).  slots: the thread's
 * CD_BIND_SLOTS x CD_BIND_SLOT_ROWS rows (96 KB, 64-byte aligned: on the
 * heap, as the caller's thread may have a small stack).  next_tile: the
 * tile this thread binds next (-1: none), whose row the triangle pass
 * fetches for writing meanwhile.  (Without it the zeroing of each row
 * stalled on its lines' reads for ownership from memory, which the
 * hardware prefetchers do not foresee: single-thread kernel 5-8% slower,
 * igea-44 and horse-98.) */
ATTR static void NAME(bind_tile)(const cd_host_bind_job *job, int64_t tile, host_pairs *list, float *slots,
                                 int64_t next_tile)
{
    const cd_host_bind_plan *plan = job->plan;
    const size_t row = (size_t)job->vertex_count * CD_TILE;
    float *restrict w = job->weights + (size_t)tile * row;
    float *next = next_tile >= 0 ? job->weights + (size_t)next_tile * row : NULL;
    const int32_t triangles = plan->chunk_tri[plan->chunk_count]; /* >= 1: a cage */
    memset(w, 0, sizeof(float) * row);
    const float *pt = job->points + (size_t)tile * 3 * CD_TILE;
    for (int32_t c = 0; c < plan->chunk_count; c++) {
        NAME(vertex_pass)(plan, plan->chunk_vertex[c], plan->chunk_vertex[c + 1], pt, slots);
        NAME(edge_pass)(plan, plan->chunk_edge[c], plan->chunk_edge[c + 1], slots);
        NAME(triangle_pass)(job, list, tile, plan->chunk_tri[c], plan->chunk_tri[c + 1], slots, w, next, triangles);
    }
}

/* mvc_normalize for a tile's row while it is in cache: the sums lane by
 * lane in vertex order (the kernel's order, so the same bits), the flags'
 * tests and the scales 1 / sum on whole vectors (normalize_flags takes the
 * tests' bits); flags_in 2 is left alone, flags_in NULL is all 0.
 * flags_in and flags_out may be the same array. */
ATTR static void NAME(normalize_row)(float *restrict w, int32_t m, const int32_t *flags_in, int32_t *flags_out)
{
    float scale[CD_TILE] __attribute__((aligned(64)));
    unsigned lost = 0, sure = 0, positive = 0;
    /* the tile's vectors side by side: their sums are independent chains
     * (one at a time, each waited for its additions' latency) */
    VF sum[CD_TILE / LANES], abs_sum[CD_TILE / LANES];
    for (int k = 0; k < CD_TILE / LANES; k++) sum[k] = abs_sum[k] = C(0.0f);
    for (int32_t v = 0; v < m; v++)
        for (int k = 0; k < CD_TILE / LANES; k++) {
            const VF x = LOAD(w + (size_t)v * CD_TILE + k * LANES);
            sum[k] = ADD(sum[k], x);
            abs_sum[k] = ADD(abs_sum[k], ABS(x));
        }
    for (int k = 0; k < CD_TILE / LANES; k++) {
        const int h = k * LANES;
        const VF s = sum[k], a = abs_sum[k], as = ABS(s), as8 = MUL(C(8.0f), as);
        lost |= BITS(GT(a, MUL(C(CD_CANCEL_RATIO), as))) << h;
        sure |= (BITS(MOR(GT(as8, a), EQ(as8, a))) & BITS(GT(a, C(0.0f)))) << h;
        positive |= BITS(GT(s, C(0.0f))) << h;
        STORE(scale + h, DIV(C(1.0f), s));
    }
    normalize_flags(lost, sure, positive, flags_in, flags_out, scale);
    for (int h = 0; h < CD_TILE; h += LANES) {
        const VF k = LOAD(scale + h);
        for (int32_t v = 0; v < m; v++) STORE(w + (size_t)v * CD_TILE + h, MUL(LOAD(w + (size_t)v * CD_TILE + h), k));
    }
}
