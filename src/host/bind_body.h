/* The body of the host MVC bind kernel (bind_kernel.c), included once per
 * ISA with the vector operations defined as macros:
 *   VF, VM (float vector, lane mask), LANES, NAME(x) (the variant's names),
 *   B(p) (broadcast *p), C(k) (constant), LOAD, STORE, ADD, SUB, MUL,
 *   FMADD(a,b,c) = a*b+c, FMSUB(a,b,c) = a*b-c, FNMADD(a,b,c) = c-a*b, MIN, MAX, ABS,
 *   DIV, SQRT, RSQRT, RCP (approximations of at least 11 bits), LT, GT, EQ, NLT_INF (not
 *   below +inf: NaN or inf), MOR, BLEND(m, f, t) (t where m), BITS(m) (lane l -> bit l),
 *   MASKV(m, v) (v where m, else 0), FLIP(m, v) (-v where m), AND, XOR (bitwise).
 * It is kernels/mvc.cl's mvc_bind, pair for pair: the same formula (mean
 * vector, the same Cephes atan), the same hard pairs (see hard_mask), with
 * the divisions and square roots replaced by reciprocal square roots and
 * reciprocals refined by one Newton step (relative error ~2 ulp instead of
 * 0.5; the tests' float tolerance is 1e-5) and one true division (1/det,
 * which decides NaN and inf as the kernel does). */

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

/* Rows of the per-triangle scratch (CD_TILE lanes each, in L1): the three
 * steps of a triangle are short dependency chains over both halves of a
 * tile (AVX2), so the out-of-order core overlaps them; one long chain per
 * half ran latency-bound at half the speed. */
#ifndef CD_BIND_SCRATCH
#define CD_BIND_SCRATCH
enum {
    S_C = 0, /* c_k, 9 rows */
    S_S2 = 9,
    S_D = 12,
    S_DET = 15,
    S_Q = 16,
    S_T = 19,
    S_R = 22,
    S_Y = 25,
    S_A = 28,
    S_B = 31,
    S_ROWS = 34
};
#endif

/* theta_k / |c_k| for theta_k = atan2(|c_k|, d_k) (d_k = a_k . a_{k+1}) in
 * two steps over the scratch, so that the six chains of a triangle (two
 * halves x three edges) overlap.  Step 1: y = 1/|c| by rsqrt and a Newton
 * step, s = |c|^2 y, the kernel's reduction of atan2 to t in [0, tan(pi/8)]
 * with t = num/den by rcp + a Newton step (den >= max(s, |d|) >=
 * sqrt(FLT_MIN) is normal; the dispatch keeps coordinates below 1e9, so den
 * < 2^126), and theta = A + B atan(t) for the kernel's three reflections.
 * Returns the lanes with |c|^2 below FLT_MIN (rsqrt flushes them): those
 * are recomputed by angle_exact. */
ATTR static inline unsigned NAME(angle_prepare)(float (*S)[CD_TILE], int k, int off)
{
    const VF s2 = LOAD(S[S_S2 + k] + off), d = LOAD(S[S_D + k] + off);
    VF y = RSQRT(s2);
    y = MUL(MUL(C(0.5f), y), FNMADD(MUL(s2, y), y, C(3.0f)));
    const VF s = MUL(s2, y), ad = ABS(d);
    const VF lo = MIN(ad, s), hi = MAX(ad, s);
    const VM reduce = GT(lo, MUL(hi, C(0.41421356237f)));
    const VF num = SUB(lo, MASKV(reduce, hi)), den = ADD(hi, MASKV(reduce, lo));
    VF r = RCP(den);
    r = MUL(r, FNMADD(den, r, C(2.0f)));
    STORE(S[S_T + k] + off, MUL(num, r));
    STORE(S[S_R + k] + off, r);
    STORE(S[S_Y + k] + off, y);
    const VM wide = GT(s, ad);
    VF a = MASKV(reduce, C(0.78539816339744831f)), b = C(1.0f);
    a = ADD(FLIP(wide, a), MASKV(wide, C(1.5707963267948966f))); /* pi/2 - a */
    b = FLIP(wide, b);
    /* behind (d < 0): pi - theta = pi/2 - (theta - pi/2), by d's sign bit */
    const VF sign = AND(d, C(-0.0f));
    a = ADD(XOR(SUB(a, C(1.5707963267948966f)), sign), C(1.5707963267948966f));
    b = XOR(b, sign);
    STORE(S[S_A + k] + off, a);
    STORE(S[S_B + k] + off, b);
    return BITS(LT(s2, C(1.17549435e-38f)));
}

/* Step 2: the kernel's Cephes polynomial atan(t) = t u(t^2), theta / s.
 * Where no reflection applies (a = 0: 0 <= s <= d tan(pi/8), far points
 * and points near a face's plane) theta / s = t u / s = u / den, without
 * 1/s, whose error would otherwise enter twice (through s and 1/s). */
ATTR static inline void NAME(angle_finish)(float (*S)[CD_TILE], int k, int off)
{
    const VF t = LOAD(S[S_T + k] + off), z = MUL(t, t), a = LOAD(S[S_A + k] + off);
    const VF p = FMADD(FMADD(FMADD(C(8.05374449538e-2f), z, C(-1.38776856032e-1f)), z, C(1.99777106478e-1f)), z,
                       C(-3.33329491539e-1f));
    const VF u = FMADD(p, z, C(1.0f));
    const VF theta = FMADD(LOAD(S[S_B + k] + off), MUL(t, u), a);
    STORE(S[S_Q + k] + off, BLEND(EQ(a, C(0.0f)), MUL(theta, LOAD(S[S_Y + k] + off)), MUL(LOAD(S[S_R + k] + off), u)));
}

/* theta / s with true square roots and divisions (the kernel's arithmetic),
 * for the rare vectors with some |c|^2 below FLT_MIN. */
ATTR static inline void NAME(angle_redo)(float (*S)[CD_TILE], int k, int off)
{
    const VF s = SQRT(LOAD(S[S_S2 + k] + off));
    STORE(S[S_Q + k] + off, DIV(NAME(angle_exact)(s, LOAD(S[S_D + k] + off)), s));
}

/* Step 1 for LANES points at p (x[], y[], z[] CD_TILE apart): a_k = p_k - x,
 * c_k = a_k x e_k, |c_k|^2, a_k . a_{k+1}, and det = a_0 . N, set to 0 for
 * near pairs (det^2 < tau^2 |N|^2 min_k |a_k|^2, det == 0, or min_k |a_k|^2
 * == 0: the kernel's elevation test), which makes their weights non-finite
 * (1/det), so step 3's finiteness test hands them back as the kernel does. */
ATTR static inline void NAME(geometry)(const float *restrict T, const float *restrict p, float (*S)[CD_TILE], int off)
{
    const VF x = LOAD(p), y = LOAD(p + CD_TILE), z = LOAD(p + 2 * CD_TILE);
    const VF ax0 = SUB(B(T + 0), x), ay0 = SUB(B(T + 1), y), az0 = SUB(B(T + 2), z);
    const VF det = FMADD(ax0, B(T + 18), FMADD(ay0, B(T + 19), MUL(az0, B(T + 20))));
    VF r2 = FMADD(ax0, ax0, FMADD(ay0, ay0, MUL(az0, az0)));
    const VF ax1 = SUB(B(T + 3), x), ay1 = SUB(B(T + 4), y), az1 = SUB(B(T + 5), z);
    STORE(S[S_D] + off, FMADD(ax0, ax1, FMADD(ay0, ay1, MUL(az0, az1))));
    r2 = MIN(r2, FMADD(ax1, ax1, FMADD(ay1, ay1, MUL(az1, az1))));
    VF cx = FMSUB(ay0, B(T + 11), MUL(az0, B(T + 10)));
    VF cy = FMSUB(az0, B(T + 9), MUL(ax0, B(T + 11)));
    VF cz = FMSUB(ax0, B(T + 10), MUL(ay0, B(T + 9)));
    STORE(S[S_C + 0] + off, cx), STORE(S[S_C + 1] + off, cy), STORE(S[S_C + 2] + off, cz);
    STORE(S[S_S2] + off, FMADD(cx, cx, FMADD(cy, cy, MUL(cz, cz))));
    const VF ax2 = SUB(B(T + 6), x), ay2 = SUB(B(T + 7), y), az2 = SUB(B(T + 8), z);
    STORE(S[S_D + 2] + off, FMADD(ax2, ax0, FMADD(ay2, ay0, MUL(az2, az0))));
    STORE(S[S_D + 1] + off, FMADD(ax1, ax2, FMADD(ay1, ay2, MUL(az1, az2))));
    r2 = MIN(r2, FMADD(ax2, ax2, FMADD(ay2, ay2, MUL(az2, az2))));
    const VM near = MOR(MOR(LT(MUL(det, det), MUL(B(T + 21), r2)), EQ(det, C(0.0f))), EQ(r2, C(0.0f)));
    STORE(S[S_DET] + off, BLEND(near, det, C(0.0f)));
    cx = FMSUB(ay1, B(T + 14), MUL(az1, B(T + 13)));
    cy = FMSUB(az1, B(T + 12), MUL(ax1, B(T + 14)));
    cz = FMSUB(ax1, B(T + 13), MUL(ay1, B(T + 12)));
    STORE(S[S_C + 3] + off, cx), STORE(S[S_C + 4] + off, cy), STORE(S[S_C + 5] + off, cz);
    STORE(S[S_S2 + 1] + off, FMADD(cx, cx, FMADD(cy, cy, MUL(cz, cz))));
    cx = FMSUB(ay2, B(T + 17), MUL(az2, B(T + 16)));
    cy = FMSUB(az2, B(T + 15), MUL(ax2, B(T + 17)));
    cz = FMSUB(ax2, B(T + 16), MUL(ay2, B(T + 15)));
    STORE(S[S_C + 6] + off, cx), STORE(S[S_C + 7] + off, cy), STORE(S[S_C + 8] + off, cz);
    STORE(S[S_S2 + 2] + off, FMADD(cx, cx, FMADD(cy, cy, MUL(cz, cz))));
}

/* Step 3: the mean vector m = sum_k theta_k / |c_k| c_k (times -1/2, in
 * 1/det), the weights w_j = m . c_{j+1} / det (unnormalised, as the
 * kernel's); hard lanes (w0 + w1 + w2 not finite, near pairs included)
 * zeroed and returned as bits. */
ATTR static inline unsigned NAME(weights)(float (*S)[CD_TILE], int off, VF w[3])
{
    const VF q0 = LOAD(S[S_Q] + off), q1 = LOAD(S[S_Q + 1] + off), q2 = LOAD(S[S_Q + 2] + off);
#define CK(i) LOAD(S[S_C + (i)] + off)
    const VF mx = FMADD(q0, CK(0), FMADD(q1, CK(3), MUL(q2, CK(6))));
    const VF my = FMADD(q0, CK(1), FMADD(q1, CK(4), MUL(q2, CK(7))));
    const VF mz = FMADD(q0, CK(2), FMADD(q1, CK(5), MUL(q2, CK(8))));
    const VF inv = DIV(C(-0.5f), LOAD(S[S_DET] + off));
    w[0] = MUL(FMADD(mx, CK(3), FMADD(my, CK(4), MUL(mz, CK(5)))), inv);
    w[1] = MUL(FMADD(mx, CK(6), FMADD(my, CK(7), MUL(mz, CK(8)))), inv);
    w[2] = MUL(FMADD(mx, CK(0), FMADD(my, CK(1), MUL(mz, CK(2)))), inv);
#undef CK
    const VM hard = NLT_INF(ABS(ADD(ADD(w[0], w[1]), w[2])));
    const unsigned bits = BITS(hard);
    if (bits) {
        w[0] = BLEND(hard, w[0], C(0.0f));
        w[1] = BLEND(hard, w[1], C(0.0f));
        w[2] = BLEND(hard, w[2], C(0.0f));
    }
    return bits;
}

/* One tile of CD_TILE points against every triangle: the tile's weight row
 * (vertex_count x CD_TILE floats) zeroed and accumulated, hard pairs
 * appended to the thread's list (per point in triangle order, as the
 * kernel lists them within a tile). */
ATTR static void NAME(bind_tile)(const cd_host_bind_job *job, int64_t tile, host_pairs *list)
{
    const int32_t nt = job->triangle_count, m = job->vertex_count;
    float *restrict w = job->weights + (size_t)tile * (size_t)m * CD_TILE;
    memset(w, 0, sizeof(float) * (size_t)m * CD_TILE);
    const float *pt = job->points + (size_t)tile * 3 * CD_TILE;
    float S[S_ROWS][CD_TILE] __attribute__((aligned(64)));
    for (int32_t t = 0; t < nt; t++) {
        const float *T = job->tris + (size_t)t * CD_TRI_STRIDE;
        /* opaque: the record's 22 broadcasts address one register, not 22
         * strength-reduced pointers */
        __asm__("" : "+r"(T));
#ifdef CD_MCA_MARKERS /* llvm-mca regions for tuning (never in the build) */
        __asm__ volatile("# LLVM-MCA-BEGIN tri");
#endif
#pragma GCC unroll 2
        for (int h = 0; h < CD_TILE; h += LANES) NAME(geometry)(T, pt + h, S, h);
        unsigned tiny = 0;
#pragma GCC unroll 2
        for (int h = 0; h < CD_TILE; h += LANES)
#pragma GCC unroll 3
            for (int k = 0; k < 3; k++) tiny |= NAME(angle_prepare)(S, k, h);
#pragma GCC unroll 2
        for (int h = 0; h < CD_TILE; h += LANES)
#pragma GCC unroll 3
            for (int k = 0; k < 3; k++) NAME(angle_finish)(S, k, h);
        if (__builtin_expect(tiny != 0, 0))
            for (int h = 0; h < CD_TILE; h += LANES)
                for (int k = 0; k < 3; k++) NAME(angle_redo)(S, k, h);
        const int32_t *tv = job->tri_vertices + 3 * (size_t)t;
#pragma GCC unroll 2
        for (int h = 0; h < CD_TILE; h += LANES) {
            VF wk[3];
            const unsigned bits = NAME(weights)(S, h, wk);
            if (__builtin_expect(bits != 0, 0)) host_pairs_add(job, list, tile * CD_TILE + h, bits, t);
#pragma GCC unroll 3
            for (int k = 0; k < 3; k++) {
                float *row = w + (size_t)tv[k] * CD_TILE + h;
                STORE(row, ADD(LOAD(row), wk[k]));
            }
        }
#ifdef CD_MCA_MARKERS
        __asm__ volatile("# LLVM-MCA-END tri");
#endif
    }
}
