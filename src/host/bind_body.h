/* The body of the host MVC bind kernel (bind_kernel.c), included once per
 * ISA with the vector operations defined as macros:
 *   VF, VM (float vector, lane mask), LANES, NAME(x) (the variant's names),
 *   B(p) (broadcast *p), C(k) (constant), LOAD, STORE, ADD, SUB, MUL,
 *   FMADD(a,b,c) = a*b+c, FMSUB(a,b,c) = a*b-c, FNMADD(a,b,c) = c-a*b, MIN, MAX, ABS,
 *   DIV, SQRT, RSQRT, RCP (approximations of at least 11 bits), LT, GT, EQ, NLT_INF (not
 *   below +inf: NaN or inf), MOR, BLEND(m, f, t) (t where m), BITS(m) (lane l -> bit l),
 *   MASKV(m, v) (v where m, else 0), FLIP(m, v) (-v where m), AND, XOR (bitwise).
 * It is kernels/mvc.cl's mvc_bind, pair for pair: the same formula (mean
 * vector, the same Cephes atan), the same hard pairs (see tri_weights), with
 * the divisions and square roots replaced by reciprocal square roots and
 * reciprocals refined by one Newton step (relative error ~2 ulp instead of
 * 0.5; the tests' float tolerance is 1e-5) and one true division (1/det,
 * which decides NaN and inf as the kernel does).  Per chunk of the plan
 * (bind_plan.h) it runs in two passes: each distinct edge's c = a x e,
 * theta / |c| and min |a|^2 into a slot, then each triangle's weights from
 * its three slots, so an edge shared by two triangles costs one angle. */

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

/* Slot rows (CD_TILE lanes each): c = a x e (3), theta / |c|, min |a|^2 of
 * the edge's two ends; and the rows of an edge while its angle is worked
 * out (a group of EDGE_GROUP edges at a time). */
#ifndef CD_BIND_BODY_ONCE /* the ISA-independent part, once per file */
#define CD_BIND_BODY_ONCE
#ifdef CD_MCA_MARKERS /* llvm-mca regions for tuning (never in the build) */
#define MCA_BEGIN(name) __asm__ volatile("# LLVM-MCA-BEGIN " name)
#define MCA_END(name) __asm__ volatile("# LLVM-MCA-END " name)
#else
#define MCA_BEGIN(name) (void)0
#define MCA_END(name) (void)0
#endif
enum { SLOT_CX, SLOT_CY, SLOT_CZ, SLOT_Q, SLOT_R2, SLOT_ROWS = CD_BIND_SLOT_ROWS };
enum { X_S2, X_D, X_T, X_R, X_Y, X_A, X_B, X_ROWS };
#define EDGE_GROUP 8
#endif

/* Pass 1, step 1, one edge record E for the tile's points pt (x[], y[],
 * z[] CD_TILE apart), into slot S and rows X: the kernel's a_k = p_k - x,
 * c_k = a_k x e_k, |c_k|^2, d_k = a_k . a_{k+1} and min |a|^2 with its
 * float operations in its order (so the near test is the kernel's, bit for
 * bit).  Returns the lanes with |c|^2 below FLT_MIN (rsqrt flushes them):
 * those take edge_redo.  The record's broadcasts are made once per tile
 * (the compiler would redo them per vector: the stores may alias E). */
ATTR static inline unsigned NAME(edge_geometry)(const float *restrict E, const float *restrict pt,
                                                float (*restrict S)[CD_TILE], float (*restrict X)[CD_TILE])
{
    const VF pax = B(E + 0), pay = B(E + 1), paz = B(E + 2), pbx = B(E + 3), pby = B(E + 4), pbz = B(E + 5);
    const VF ex = B(E + 6), ey = B(E + 7), ez = B(E + 8);
    unsigned tiny = 0;
#pragma GCC unroll 2
    for (int h = 0; h < CD_TILE; h += LANES) {
        const float *p = pt + h;
        const VF x = LOAD(p), y = LOAD(p + CD_TILE), z = LOAD(p + 2 * CD_TILE);
        const VF ax = SUB(pax, x), ay = SUB(pay, y), az = SUB(paz, z);
        const VF bx = SUB(pbx, x), by = SUB(pby, y), bz = SUB(pbz, z);
        STORE(X[X_D] + h, FMADD(ax, bx, FMADD(ay, by, MUL(az, bz))));
        STORE(S[SLOT_R2] + h,
              MIN(FMADD(ax, ax, FMADD(ay, ay, MUL(az, az))), FMADD(bx, bx, FMADD(by, by, MUL(bz, bz)))));
        const VF cx = FMSUB(ay, ez, MUL(az, ey));
        const VF cy = FMSUB(az, ex, MUL(ax, ez));
        const VF cz = FMSUB(ax, ey, MUL(ay, ex));
        STORE(S[SLOT_CX] + h, cx), STORE(S[SLOT_CY] + h, cy), STORE(S[SLOT_CZ] + h, cz);
        const VF s2 = FMADD(cx, cx, FMADD(cy, cy, MUL(cz, cz)));
        STORE(X[X_S2] + h, s2);
        tiny |= BITS(LT(s2, C(1.17549435e-38f)));
    }
    return tiny;
}

/* Step 2 of theta / |c| for theta = atan2(|c|, d): y = 1/|c| by rsqrt and
 * a Newton step, |c| = |c|^2 y, the kernel's reduction of atan2 to t in
 * [0, tan(pi/8)] with t = num/den by rcp and a Newton step (den >=
 * max(|c|, |d|) >= sqrt(FLT_MIN) is normal; the dispatch keeps coordinates
 * below 1e9, so den < 2^126), and theta = A + B atan(t) for the kernel's
 * three reflections (built by logic ops, off the FMA pipes).  The steps
 * are separate loops over a group of edges so that the out-of-order core
 * overlaps their short chains (one long chain per edge ran latency-bound). */
ATTR static inline void NAME(edge_rsqrt)(float (*restrict X)[CD_TILE], int off)
{
    const VF s2 = LOAD(X[X_S2] + off);
    VF y = RSQRT(s2);
    y = MUL(MUL(C(0.5f), y), FNMADD(MUL(s2, y), y, C(3.0f)));
    STORE(X[X_Y] + off, y);
    STORE(X[X_T] + off, MUL(s2, y));
}

ATTR static inline void NAME(edge_prepare)(float (*restrict X)[CD_TILE], int off)
{
    const VF s = LOAD(X[X_T] + off), d = LOAD(X[X_D] + off), ad = ABS(d);
    const VF lo = MIN(ad, s), hi = MAX(ad, s);
    const VM reduce = GT(lo, MUL(hi, C(0.41421356237f)));
    const VF num = SUB(lo, MASKV(reduce, hi)), den = ADD(hi, MASKV(reduce, lo));
    VF r = RCP(den);
    r = MUL(r, FNMADD(den, r, C(2.0f)));
    STORE(X[X_T] + off, MUL(num, r));
    STORE(X[X_R] + off, r);
    const VM wide = GT(s, ad);
    VF a = MASKV(reduce, C(0.78539816339744831f)), b = C(1.0f);
    a = ADD(FLIP(wide, a), MASKV(wide, C(1.5707963267948966f))); /* pi/2 - a */
    b = FLIP(wide, b);
    /* behind (d < 0): pi - theta = pi/2 - (theta - pi/2), by d's sign bit */
    const VF sign = AND(d, C(-0.0f));
    a = ADD(XOR(SUB(a, C(1.5707963267948966f)), sign), C(1.5707963267948966f));
    b = XOR(b, sign);
    STORE(X[X_A] + off, a);
    STORE(X[X_B] + off, b);
}

/* Step 3: the kernel's Cephes polynomial atan(t) = t u(t^2), theta / |c|
 * into the slot.  Where no reflection applies (a = 0: 0 <= |c| <= d
 * tan(pi/8), far points and points near a face's plane) theta / |c| =
 * u / den without 1/|c|, whose error would otherwise enter twice. */
ATTR static inline void NAME(edge_finish)(float (*restrict X)[CD_TILE], float (*restrict S)[CD_TILE], int off)
{
    const VF t = LOAD(X[X_T] + off), z = MUL(t, t), a = LOAD(X[X_A] + off);
    const VF p = FMADD(FMADD(FMADD(C(8.05374449538e-2f), z, C(-1.38776856032e-1f)), z, C(1.99777106478e-1f)), z,
                       C(-3.33329491539e-1f));
    const VF u = FMADD(p, z, C(1.0f));
    const VF theta = FMADD(LOAD(X[X_B] + off), MUL(t, u), a);
    STORE(S[SLOT_Q] + off, BLEND(EQ(a, C(0.0f)), MUL(theta, LOAD(X[X_Y] + off)), MUL(LOAD(X[X_R] + off), u)));
}

/* theta / |c| with true square roots and divisions (the kernel's
 * arithmetic), for the rare vectors with some |c|^2 below FLT_MIN. */
ATTR static inline void NAME(edge_redo)(float (*restrict X)[CD_TILE], float (*restrict S)[CD_TILE], int off)
{
    const VF s = SQRT(LOAD(X[X_S2] + off));
    STORE(S[SLOT_Q] + off, DIV(NAME(angle_exact)(s, LOAD(X[X_D] + off)), s));
}

/* Pass 1 over the chunk's edge records e0 .. e1-1 for the tile's points pt,
 * EDGE_GROUP edges at a time, step by step. */
ATTR static void NAME(edge_pass)(const cd_host_bind_plan *plan, int32_t e0, int32_t e1, const float *restrict pt,
                                 float (*restrict slots)[CD_TILE])
{
    const float *restrict edges = plan->edges;
    float X[EDGE_GROUP * X_ROWS][CD_TILE] __attribute__((aligned(64)));
    for (int32_t g = e0; g < e1; g += EDGE_GROUP) {
        const int n = e1 - g < EDGE_GROUP ? (int)(e1 - g) : EDGE_GROUP;
        float(*S[EDGE_GROUP])[CD_TILE];
        for (int i = 0; i < n; i++) S[i] = slots + SLOT_ROWS * plan->record_slot[g + i];
        unsigned tiny = 0;
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("geometry");
            tiny |= NAME(edge_geometry)(edges + (size_t)(g + i) * CD_EDGE_STRIDE, pt, S[i], X + X_ROWS * i);
            MCA_END("geometry");
        }
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("rsqrt");
#pragma GCC unroll 2
            for (int h = 0; h < CD_TILE; h += LANES) NAME(edge_rsqrt)(X + X_ROWS * i, h);
            MCA_END("rsqrt");
        }
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("prepare");
#pragma GCC unroll 2
            for (int h = 0; h < CD_TILE; h += LANES) NAME(edge_prepare)(X + X_ROWS * i, h);
            MCA_END("prepare");
        }
        for (int i = 0; i < n; i++) {
            MCA_BEGIN("finish");
#pragma GCC unroll 2
            for (int h = 0; h < CD_TILE; h += LANES) NAME(edge_finish)(X + X_ROWS * i, S[i], h);
            MCA_END("finish");
        }
        if (__builtin_expect(tiny != 0, 0))
            for (int i = 0; i < n; i++)
                for (int h = 0; h < CD_TILE; h += LANES) {
                    const VF s2 = LOAD(X[X_ROWS * i + X_S2] + h);
                    if (BITS(LT(s2, C(1.17549435e-38f)))) NAME(edge_redo)(X + X_ROWS * i, S[i], h);
                }
    }
}

/* Pass 2, triangle R for the tile's points pt from its three slots (signs
 * flip the edges it runs backwards), added to the tile's weight row w:
 * det = a_0 . N, set to 0 for near pairs (det^2 < tau^2 |N|^2 min_k
 * |a_k|^2, det == 0, or min_k |a_k|^2 == 0: the kernel's elevation test),
 * which makes their weights non-finite (1/det); the mean vector m = sum_k
 * theta_k / |c_k| c_k (times -1/2, in 1/det) and the weights w_j = m .
 * c_{j+1} / det (unnormalised, as the kernel's); hard lanes (w0 + w1 + w2
 * not finite, near pairs included) are left out and listed. */
ATTR static inline void NAME(triangle)(const cd_host_bind_job *job, host_pairs *list, int64_t tile, int32_t t,
                                       const float *restrict pt, const float *restrict slots, float *restrict w)
{
    const cd_host_tri *R = job->plan->tris + t;
    const float *S0 = slots + R->slot[0], *S1 = slots + R->slot[1], *S2 = slots + R->slot[2];
    float *W0 = w + R->row[0], *W1 = w + R->row[1], *W2 = w + R->row[2];
    const VF p0x = B(R->p0), p0y = B(R->p0 + 1), p0z = B(R->p0 + 2);
    const VF nx = B(R->normal), ny = B(R->normal + 1), nz = B(R->normal + 2), near2 = B(&R->near2);
    const VF g0 = B(R->sign), g1 = B(R->sign + 1), g2 = B(R->sign + 2);
#define ROW(S, r) LOAD(S + (r)*CD_TILE + h)
#pragma GCC unroll 2
    for (int h = 0; h < CD_TILE; h += LANES) {
        const float *p = pt + h;
        const VF ax0 = SUB(p0x, LOAD(p)), ay0 = SUB(p0y, LOAD(p + CD_TILE)), az0 = SUB(p0z, LOAD(p + 2 * CD_TILE));
        VF det = FMADD(ax0, nx, FMADD(ay0, ny, MUL(az0, nz)));
        const VF r2 = MIN(MIN(ROW(S0, SLOT_R2), ROW(S1, SLOT_R2)), ROW(S2, SLOT_R2));
        const VM near = MOR(MOR(LT(MUL(det, det), MUL(near2, r2)), EQ(det, C(0.0f))), EQ(r2, C(0.0f)));
        det = BLEND(near, det, C(0.0f));
        const VF q0 = XOR(ROW(S0, SLOT_Q), g0), q1 = XOR(ROW(S1, SLOT_Q), g1), q2 = XOR(ROW(S2, SLOT_Q), g2);
        const VF mx = FMADD(q0, ROW(S0, SLOT_CX), FMADD(q1, ROW(S1, SLOT_CX), MUL(q2, ROW(S2, SLOT_CX))));
        const VF my = FMADD(q0, ROW(S0, SLOT_CY), FMADD(q1, ROW(S1, SLOT_CY), MUL(q2, ROW(S2, SLOT_CY))));
        const VF mz = FMADD(q0, ROW(S0, SLOT_CZ), FMADD(q1, ROW(S1, SLOT_CZ), MUL(q2, ROW(S2, SLOT_CZ))));
        const VF inv = DIV(C(-0.5f), det);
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

/* One tile of CD_TILE points against every triangle, chunk by chunk: the
 * tile's weight row (vertex_count x CD_TILE floats) zeroed and accumulated,
 * hard pairs appended to the thread's list (per point in triangle order, as
 * the kernel lists them within a tile). */
ATTR static void NAME(bind_tile)(const cd_host_bind_job *job, int64_t tile, host_pairs *list)
{
    const cd_host_bind_plan *plan = job->plan;
    float *restrict w = job->weights + (size_t)tile * (size_t)job->vertex_count * CD_TILE;
    memset(w, 0, sizeof(float) * (size_t)job->vertex_count * CD_TILE);
    const float *pt = job->points + (size_t)tile * 3 * CD_TILE;
    float slots[CD_BIND_SLOTS * CD_BIND_SLOT_ROWS][CD_TILE] __attribute__((aligned(64)));
    for (int32_t c = 0; c < plan->chunk_count; c++) {
        const int32_t e0 = plan->chunk_edge[c], e1 = plan->chunk_edge[c + 1];
        NAME(edge_pass)(plan, e0, e1, pt, slots);
        for (int32_t t = plan->chunk_tri[c]; t < plan->chunk_tri[c + 1]; t++) {
            MCA_BEGIN("tri");
            NAME(triangle)(job, list, tile, t, pt, &slots[0][0], w);
            MCA_END("tri");
        }
    }
}

/* mvc_normalize for a tile none of whose pairs is hard, while its row is in
 * cache: the sums lane by lane in vertex order (the kernel's order, so the
 * same bits), the flags and scales from them (normalize_lanes). */
ATTR static void NAME(normalize_clean)(float *restrict w, int32_t m, int32_t *restrict flags_out)
{
    static const int32_t none[CD_TILE];
    float sum[CD_TILE] __attribute__((aligned(64))), asum[CD_TILE] __attribute__((aligned(64)));
    float scale[CD_TILE] __attribute__((aligned(64)));
    for (int h = 0; h < CD_TILE; h += LANES) {
        VF s = C(0.0f), a = C(0.0f);
        for (int32_t v = 0; v < m; v++) {
            const VF x = LOAD(w + (size_t)v * CD_TILE + h);
            s = ADD(s, x);
            a = ADD(a, ABS(x));
        }
        STORE(sum + h, s);
        STORE(asum + h, a);
    }
    normalize_lanes(sum, asum, none, flags_out, scale);
    for (int h = 0; h < CD_TILE; h += LANES) {
        const VF k = LOAD(scale + h);
        for (int32_t v = 0; v < m; v++) STORE(w + (size_t)v * CD_TILE + h, MUL(LOAD(w + (size_t)v * CD_TILE + h), k));
    }
}
