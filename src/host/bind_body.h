/* The body of the host MVC bind kernel (bind_kernel.c), included once per
 * ISA with the vector operations defined as macros:
 *   VF, VM (float vector, lane mask), LANES, NAME(x) (the variant's names),
 *   B(p) (broadcast *p), C(k) (constant), LOAD, STORE, ADD, SUB, MUL,
 *   FMADD(a,b,c) = a*b+c, FMSUB(a,b,c) = a*b-c, FNMADD(a,b,c) = c-a*b, MIN, MAX, ABS,
 *   DIV, SQRT, RSQRT, RCP (approximations of at least 11 bits), LT, GT, EQ, NLT_INF (not
 *   below +inf: NaN or inf), MOR, BLEND(m, f, t) (t where m), BITS(m) (lane l -> bit l).
 * It is kernels/mvc.cl's mvc_bind, pair for pair: the same formula (mean
 * vector, the same Cephes atan), the same hard pairs (see hard_mask), with
 * the divisions and square roots replaced by reciprocal square roots and
 * reciprocals refined by one Newton step (relative error ~2 ulp instead of
 * 0.5; the tests' float tolerance is 1e-5) and one true division (1/det,
 * which decides NaN and inf as the kernel does). */

/* theta / s for theta = atan2(s, d), s >= 0, as the kernel's angle() with
 * the division t = num/den by rcp + one Newton step (den >= max(s, |d|) >=
 * sqrt(FLT_MIN) is normal here: smaller s take angle_exact; the dispatch
 * keeps coordinates below 1e9, so den < 2^126); inv_s ~ 1/s.  For small
 * angles (0 <= s <= d tan(pi/8): far points, points near a face's plane)
 * atan(t) = t u(t^2) with t = s/d gives theta/s = u/d without 1/s, whose
 * error would otherwise enter twice (through s = |c|^2 / |c| and 1/s). */
ATTR static inline VF NAME(angle_over)(VF s, VF d, VF inv_s)
{
    const VF ad = ABS(d);
    const VF lo = MIN(ad, s), hi = MAX(ad, s);
    const VM reduce = GT(lo, MUL(hi, C(0.41421356237f)));
    const VF num = BLEND(reduce, lo, SUB(lo, hi));
    const VF den = BLEND(reduce, hi, ADD(lo, hi));
    VF r = RCP(den);
    r = MUL(r, FNMADD(den, r, C(2.0f)));
    const VF t = MUL(num, r), z = MUL(t, t);
    VF p = FMADD(FMADD(FMADD(C(8.05374449538e-2f), z, C(-1.38776856032e-1f)), z, C(1.99777106478e-1f)), z,
                 C(-3.33329491539e-1f));
    const VF u = FMADD(p, z, C(1.0f));
    const VM wide = GT(s, ad), behind = LT(d, C(0.0f));
    p = MUL(t, u);
    p = BLEND(reduce, p, ADD(p, C(0.78539816339744831f)));
    p = BLEND(wide, p, SUB(C(1.5707963267948966f), p));
    p = BLEND(behind, p, SUB(C(3.1415926535897931f), p));
    return BLEND(MOR(MOR(reduce, wide), behind), MUL(r, u), MUL(p, inv_s));
}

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

/* theta / |c| from |c|^2 and a_k . a_{k+1}: one rsqrt and a Newton step
 * give 1/|c| and |c| = |c|^2 / |c|. */
ATTR static inline VF NAME(angle_over_s)(VF s2, VF d)
{
    VF y = RSQRT(s2);
    y = MUL(MUL(C(0.5f), y), FNMADD(MUL(s2, y), y, C(3.0f)));
    return NAME(angle_over)(MUL(s2, y), d, y);
}

/* One triangle against LANES points (x, y, z): the three weights (times
 * the kernel's -1/2 in mvc_normalize's convention: unnormalised) in w[0..2],
 * hard lanes zeroed; returns the hard lanes as bits.  The hard pairs are the
 * kernel's: det^2 < tau^2 |N|^2 min_k |a_k|^2, det == 0, min_k |a_k|^2 == 0,
 * or w0 + w1 + w2 not finite. */
ATTR static inline unsigned NAME(pair_block)(const float *restrict T, VF x, VF y, VF z, VF w[3])
{
    /* a_k = p_k - x; c_k = a_k x e_k; the Gram entries c_j . c_k replace the
     * mean vector m = sum g_k c_k (w_j = m . c_{j+1} / det), so c_k dies early */
    const VF ax0 = SUB(B(T + 0), x), ay0 = SUB(B(T + 1), y), az0 = SUB(B(T + 2), z);
    const VF det = FMADD(ax0, B(T + 18), FMADD(ay0, B(T + 19), MUL(az0, B(T + 20))));
    VF r2 = FMADD(ax0, ax0, FMADD(ay0, ay0, MUL(az0, az0)));
    const VF ax1 = SUB(B(T + 3), x), ay1 = SUB(B(T + 4), y), az1 = SUB(B(T + 5), z);
    const VF d01 = FMADD(ax0, ax1, FMADD(ay0, ay1, MUL(az0, az1)));
    r2 = MIN(r2, FMADD(ax1, ax1, FMADD(ay1, ay1, MUL(az1, az1))));
    const VF cx0 = FMSUB(ay0, B(T + 11), MUL(az0, B(T + 10)));
    const VF cy0 = FMSUB(az0, B(T + 9), MUL(ax0, B(T + 11)));
    const VF cz0 = FMSUB(ax0, B(T + 10), MUL(ay0, B(T + 9)));
    const VF s0 = FMADD(cx0, cx0, FMADD(cy0, cy0, MUL(cz0, cz0)));
    const VF ax2 = SUB(B(T + 6), x), ay2 = SUB(B(T + 7), y), az2 = SUB(B(T + 8), z);
    const VF d20 = FMADD(ax2, ax0, FMADD(ay2, ay0, MUL(az2, az0)));
    const VF d12 = FMADD(ax1, ax2, FMADD(ay1, ay2, MUL(az1, az2)));
    r2 = MIN(r2, FMADD(ax2, ax2, FMADD(ay2, ay2, MUL(az2, az2))));
    const VM near = MOR(MOR(LT(MUL(det, det), MUL(B(T + 21), r2)), EQ(det, C(0.0f))), EQ(r2, C(0.0f)));
    const VF cx1 = FMSUB(ay1, B(T + 14), MUL(az1, B(T + 13)));
    const VF cy1 = FMSUB(az1, B(T + 12), MUL(ax1, B(T + 14)));
    const VF cz1 = FMSUB(ax1, B(T + 13), MUL(ay1, B(T + 12)));
    const VF s1 = FMADD(cx1, cx1, FMADD(cy1, cy1, MUL(cz1, cz1)));
    const VF g01 = FMADD(cx0, cx1, FMADD(cy0, cy1, MUL(cz0, cz1)));
    const VF cx2 = FMSUB(ay2, B(T + 17), MUL(az2, B(T + 16)));
    const VF cy2 = FMSUB(az2, B(T + 15), MUL(ax2, B(T + 17)));
    const VF cz2 = FMSUB(ax2, B(T + 16), MUL(ay2, B(T + 15)));
    const VF s2 = FMADD(cx2, cx2, FMADD(cy2, cy2, MUL(cz2, cz2)));
    const VF g12 = FMADD(cx1, cx2, FMADD(cy1, cy2, MUL(cz1, cz2)));
    const VF g20 = FMADD(cx2, cx0, FMADD(cy2, cy0, MUL(cz2, cz0)));
    VF q0, q1, q2; /* theta_k / |c_k| */
    if (BITS(LT(MIN(MIN(s0, s1), s2), C(1.17549435e-38f)))) {
        const VF r0 = SQRT(s0), r1 = SQRT(s1), rr2 = SQRT(s2);
        q0 = DIV(NAME(angle_exact)(r0, d01), r0);
        q1 = DIV(NAME(angle_exact)(r1, d12), r1);
        q2 = DIV(NAME(angle_exact)(rr2, d20), rr2);
    } else {
        q0 = NAME(angle_over_s)(s0, d01);
        q1 = NAME(angle_over_s)(s1, d12);
        q2 = NAME(angle_over_s)(s2, d20);
    }
    const VF inv = DIV(C(-0.5f), det);
    const VF mx = FMADD(q0, cx0, FMADD(q1, cx1, MUL(q2, cx2)));
    const VF my = FMADD(q0, cy0, FMADD(q1, cy1, MUL(q2, cy2)));
    const VF mz = FMADD(q0, cz0, FMADD(q1, cz1, MUL(q2, cz2)));
    w[0] = MUL(FMADD(mx, cx1, FMADD(my, cy1, MUL(mz, cz1))), inv);
    w[1] = MUL(FMADD(mx, cx2, FMADD(my, cy2, MUL(mz, cz2))), inv);
    w[2] = MUL(FMADD(mx, cx0, FMADD(my, cy0, MUL(mz, cz0))), inv);
    (void)g01, (void)g12, (void)g20;
    const VM hard = MOR(near, NLT_INF(ABS(ADD(ADD(w[0], w[1]), w[2]))));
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
    for (int32_t t = 0; t < nt; t++) {
        const float *const T = job->tris + (size_t)t * CD_TRI_STRIDE;
        const int32_t *tv = job->tri_vertices + 3 * (size_t)t;
        for (int h = 0; h < CD_TILE / LANES; h++) {
            const float *p = pt + h * LANES, *Th = T;
            /* opaque pointers: the points are reloaded from L1 every
             * triangle instead of holding 3 x CD_TILE / LANES registers, and
             * the record's broadcasts use one base register (not 17
             * hoisted addresses) */
            __asm__("" : "+r"(p), "+r"(Th));
            VF wk[3];
            const unsigned bits = NAME(pair_block)(Th, LOAD(p), LOAD(p + CD_TILE), LOAD(p + 2 * CD_TILE), wk);
            if (bits) host_pairs_add(job, list, tile * CD_TILE + h * LANES, bits, t);
            for (int k = 0; k < 3; k++) {
                float *row = w + (size_t)tv[k] * CD_TILE + h * LANES;
                STORE(row, ADD(LOAD(row), wk[k]));
            }
        }
    }
}
