/* cd_mvc_pair_regular on LANES pairs at once (pairs1) or on two vectors'
 * worth (pairs2), included by careful_pair.c once per instruction set with
 * VD (a vector of LANES doubles), MASK and the operations below defined,
 * and NAME and ATTR.  The same operations in the same order as
 * careful_pair.c's scalar code (IEEE: the same bits), selects for its
 * branches. */

/* V independent vectors at a time, statement by statement (1 or 2 pairs'
 * vectors; angle takes their 3 V edges, up to 6): each chain of divisions
 * and square roots is long (about 150 cycles), so the core overlaps the
 * chains where it waited on one.  V is a constant where these are inlined
 * (pairs_of). */
#define EACH for (int v = 0; v < V; v++)

ATTR static inline __attribute__((always_inline)) void NAME(angle)(int V, const VD *s, const VD *d, VD *out)
{
    VD ad[6], small[6], big[6], x[6], z[6], p[6], q[6], a[6];
    MASK s_big[6], reduce[6];
    EACH ad[v] = ABS(d[v]);
    EACH s_big[v] = GT(s[v], ad[v]);
    EACH small[v] = BLEND(s_big[v], ad[v], s[v]);
    EACH big[v] = BLEND(s_big[v], s[v], ad[v]);
    EACH big[v] = BLEND(GT(big[v], SET1(0)), big[v], SET1(1)); /* s = d = 0 (a discarded lane): no 0 / 0 */
    EACH reduce[v] = GT(small[v], MUL(SET1(0.66), big[v]));
    EACH x[v] = DIV(BLEND(reduce[v], SUB(small[v], big[v]), small[v]), BLEND(reduce[v], ADD(small[v], big[v]), big[v]));
    EACH z[v] = MUL(x[v], x[v]);
    EACH p[v] = ADD(MUL(SET1(CD_ATAN_P[0]), z[v]), SET1(CD_ATAN_P[1]));
    EACH q[v] = ADD(z[v], SET1(CD_ATAN_Q[0]));
    for (int i = 2; i < 5; i++) EACH p[v] = ADD(MUL(p[v], z[v]), SET1(CD_ATAN_P[i]));
    for (int i = 1; i < 5; i++) EACH q[v] = ADD(MUL(q[v], z[v]), SET1(CD_ATAN_Q[i]));
    EACH a[v] = ADD(x[v], MUL(x[v], DIV(MUL(z[v], p[v]), q[v])));
    EACH a[v] = BLEND(reduce[v], ADD(ADD(a[v], SET1(0.5 * CD_ATAN_MOREBITS)), SET1(CD_ATAN_PIO4)), a[v]);
    EACH a[v] = BLEND(s_big[v], ADD(SUB(SET1(CD_ATAN_PIO2), a[v]), SET1(CD_ATAN_MOREBITS)), a[v]);
    EACH out[v] = BLEND(LT(d[v], SET1(0)), ADD(SUB(SET1(2 * CD_ATAN_PIO2), a[v]), SET1(2 * CD_ATAN_MOREBITS)), a[v]);
}

/* Lanes first .. first+LANES-1 of the batch into in (lanes past count
 * repeat the first pair): each lane's triangle fields and point loaded as
 * rows and transposed in registers, then stored as whole vectors.
 * (Copying them one double at a time had cost a third of the batch: and
 * the arithmetic's vector loads then waited for those scalar stores to
 * reach the cache, as a store is forwarded only to a load it covers.) */
ATTR static void NAME(stage)(const cd_tri_geom *tris, const int32_t *tri, const double *x, int count, int first,
                             pair_lanes *in)
{
    VD rows[LANES];
    double *const fields = &in->p[0][0][0];
    for (int block = 0; block * LANES < CD_TRI_GEOM_BATCH_FIELDS; block++) {
        for (int l = 0; l < LANES; l++) {
            const int from = first + l < count ? first + l : 0;
            rows[l] = LD((const double *)&tris[tri[from]] + block * LANES);
        }
        TRANSPOSE(rows);
        for (int f = 0; f < LANES && block * LANES + f < CD_TRI_GEOM_BATCH_FIELDS; f++)
            ST(fields + (size_t)(block * LANES + f) * CD_PAIR_BATCH + first, rows[f]);
    }
    for (int l = 0; l < LANES; l++) {
        const int from = first + l < count ? first + l : 0;
        rows[l] = LOAD3(x + 3 * from);
    }
    TRANSPOSE(rows);
    for (int j = 0; j < 3; j++) ST(&in->x[j][first], rows[j]);
}

/* Lanes first .. first+V*LANES-1 of in: w[i][l] and regular[l] (the
 * CD_PAIR_BATCH_ flags). */
ATTR static inline __attribute__((always_inline)) void NAME(pairs_of)(int V, const pair_lanes *in, int first,
                                                                      double snap, double near, double min_elevation,
                                                                      double w[3][CD_PAIR_BATCH], int *regular)
{
#define IN(field) LD(&in->field[first + v * LANES])
    VD a[2][3][3], c[2][3][3], g[2][3], det[2], height[2], dmin2[2], divisor[2];
    MASK ok[2];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) EACH a[v][k][j] = SUB(IN(p[k][j]), IN(x[j]));
    EACH det[v] = ADD(ADD(MUL(a[v][0][0], IN(n[0])), MUL(a[v][0][1], IN(n[1]))), MUL(a[v][0][2], IN(n[2])));
    EACH height[v] = DIV(ABS(det[v]), IN(nlen));
    EACH dmin2[v] = SET1(INFINITY);
    for (int k = 0; k < 3; k++)
        EACH dmin2[v] = MIN(
            dmin2[v], ADD(ADD(MUL(a[v][k][0], a[v][k][0]), MUL(a[v][k][1], a[v][k][1])), MUL(a[v][k][2], a[v][k][2])));
    EACH ok[v] = MAND(MAND(GT(height[v], SET1(snap)),
                           GE(MUL(height[v], height[v]), MUL(SET1(min_elevation * min_elevation), dmin2[v]))),
                      LE(dmin2[v], MUL(SET1(CD_QUAD_FAR2), IN(max_edge2))));
    EACH
    {
        /* cd_pair_near_plane's test, the same expression: lanes beyond it are not near */
        const unsigned bits = MASKBITS(ok[v]), beyond = MASKBITS(GT(ABS(det[v]), MUL(SET1(near), IN(nlen))));
        for (int l = 0; l < LANES; l++)
            regular[first + v * LANES + l] = ((bits >> l) & 1 ? CD_PAIR_BATCH_REGULAR : 0) |
                                             ((beyond >> l) & 1 ? 0 : CD_PAIR_BATCH_NEAR_PLANE);
    }
    EACH divisor[v] = BLEND(ok[v], det[v], SET1(1)); /* det = 0 only where the scalar code stops */
    /* the three edges of the V vectors as 3 V chains side by side (edge
     * k of vector v is chain 3 v + k): the scheduler then holds all of
     * them at once, where a loop over the edges had left one edge's
     * divisions waiting on the last */
    VD s[6], dot[6], theta[6];
    for (int k = 0; k < 3; k++) {
        const int k1 = k == 2 ? 0 : k + 1;
        VD e[2][3];
        for (int j = 0; j < 3; j++) EACH e[v][j] = SUB(IN(p[k1][j]), IN(p[k][j]));
        EACH c[v][k][0] = SUB(MUL(a[v][k][1], e[v][2]), MUL(a[v][k][2], e[v][1]));
        EACH c[v][k][1] = SUB(MUL(a[v][k][2], e[v][0]), MUL(a[v][k][0], e[v][2]));
        EACH c[v][k][2] = SUB(MUL(a[v][k][0], e[v][1]), MUL(a[v][k][1], e[v][0]));
        EACH s[3 * v + k] = SQRT(
            ADD(ADD(MUL(c[v][k][0], c[v][k][0]), MUL(c[v][k][1], c[v][k][1])), MUL(c[v][k][2], c[v][k][2])));
        EACH dot[3 * v + k] = ADD(ADD(MUL(a[v][k][0], a[v][k1][0]), MUL(a[v][k][1], a[v][k1][1])),
                                  MUL(a[v][k][2], a[v][k1][2]));
    }
    NAME(angle)(3 * V, s, dot, theta);
    for (int k = 0; k < 3; k++) EACH
        {
            const int e = 3 * v + k;
            const MASK s_pos = GT(s[e], SET1(0)), dot_pos = GT(dot[e], SET1(0));
            g[v][k] = DIV(BLEND(s_pos, theta[e], BLEND(dot_pos, SET1(1), SET1(0))),
                          BLEND(s_pos, s[e], BLEND(dot_pos, dot[e], SET1(1))));
        }
    EACH
    {
        VD m[3];
        for (int j = 0; j < 3; j++)
            m[j] = ADD(ADD(MUL(g[v][0], c[v][0][j]), MUL(g[v][1], c[v][1][j])), MUL(g[v][2], c[v][2][j]));
        const VD factor = DIV(SET1(-0.5), divisor[v]);
        for (int i = 0; i < 3; i++) {
            const int i1 = i == 2 ? 0 : i + 1;
            ST(&w[i][first + v * LANES],
               MUL(ADD(ADD(MUL(m[0], c[v][i1][0]), MUL(m[1], c[v][i1][1])), MUL(m[2], c[v][i1][2])), factor));
        }
    }
#undef IN
}
#undef EACH

ATTR static void NAME(pairs1)(const pair_lanes *in, int first, double snap, double near, double min_elevation,
                              double w[3][CD_PAIR_BATCH], int *regular)
{
    NAME(pairs_of)(1, in, first, snap, near, min_elevation, w, regular);
}

ATTR static void NAME(pairs2)(const pair_lanes *in, int first, double snap, double near, double min_elevation,
                              double w[3][CD_PAIR_BATCH], int *regular)
{
    NAME(pairs_of)(2, in, first, snap, near, min_elevation, w, regular);
}
