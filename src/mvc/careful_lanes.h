/* cd_mvc_pair_regular on LANES pairs at once, included by careful_pair.c
 * once per instruction set with VD (a vector of LANES doubles), MASK and
 * the operations below defined, and NAME and ATTR.  The same operations in
 * the same order as careful_pair.c's scalar code (IEEE: the same bits),
 * selects for its branches. */

ATTR static VD NAME(angle)(VD s, VD d)
{
    const VD ad = ABS(d);
    const MASK s_big = GT(s, ad);
    const VD small = BLEND(s_big, ad, s);
    VD big = BLEND(s_big, s, ad);
    big = BLEND(GT(big, SET1(0)), big, SET1(1)); /* s = d = 0 (a discarded lane): no 0 / 0 */
    const MASK reduce = GT(small, MUL(SET1(0.66), big));
    const VD x = DIV(BLEND(reduce, SUB(small, big), small), BLEND(reduce, ADD(small, big), big)), z = MUL(x, x);
    VD p = ADD(MUL(SET1(CD_ATAN_P[0]), z), SET1(CD_ATAN_P[1]));
    for (int i = 2; i < 5; i++) p = ADD(MUL(p, z), SET1(CD_ATAN_P[i]));
    VD q = ADD(z, SET1(CD_ATAN_Q[0]));
    for (int i = 1; i < 5; i++) q = ADD(MUL(q, z), SET1(CD_ATAN_Q[i]));
    VD a = ADD(x, MUL(x, DIV(MUL(z, p), q)));
    a = BLEND(reduce, ADD(ADD(a, SET1(0.5 * CD_ATAN_MOREBITS)), SET1(CD_ATAN_PIO4)), a);
    a = BLEND(s_big, ADD(SUB(SET1(CD_ATAN_PIO2), a), SET1(CD_ATAN_MOREBITS)), a);
    return BLEND(LT(d, SET1(0)), ADD(SUB(SET1(2 * CD_ATAN_PIO2), a), SET1(2 * CD_ATAN_MOREBITS)), a);
}

/* Lanes first .. first+LANES-1 of in: w[i][l] and regular[l]. */
ATTR static void NAME(pairs)(const pair_lanes *in, int first, double snap, double w[3][CD_PAIR_BATCH], int *regular)
{
#define IN(field) LD(&in->field[first])
    VD a[3][3], c[3][3], g[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) a[k][j] = SUB(IN(p[k][j]), IN(x[j]));
    const VD det = ADD(ADD(MUL(a[0][0], IN(n[0])), MUL(a[0][1], IN(n[1]))), MUL(a[0][2], IN(n[2])));
    const VD height = DIV(ABS(det), IN(nlen));
    VD dmin2 = SET1(INFINITY);
    for (int k = 0; k < 3; k++)
        dmin2 = MIN(dmin2, ADD(ADD(MUL(a[k][0], a[k][0]), MUL(a[k][1], a[k][1])), MUL(a[k][2], a[k][2])));
    const VD dmin = SQRT(dmin2);
    const MASK ok = MAND(MAND(GT(height, SET1(snap)), GE(height, MUL(SET1(CD_QUAD_ELEVATION), dmin))),
                         LE(MUL(dmin, dmin), MUL(SET1(CD_QUAD_FAR2), IN(max_edge2))));
    const unsigned bits = MASKBITS(ok);
    for (int l = 0; l < LANES; l++) regular[first + l] = (bits >> l) & 1;
    const VD divisor = BLEND(ok, det, SET1(1)); /* det = 0 only where the scalar code stops */
    for (int k = 0; k < 3; k++) {
        const int k1 = k == 2 ? 0 : k + 1;
        VD e[3];
        for (int j = 0; j < 3; j++) e[j] = SUB(IN(p[k1][j]), IN(p[k][j]));
        c[k][0] = SUB(MUL(a[k][1], e[2]), MUL(a[k][2], e[1]));
        c[k][1] = SUB(MUL(a[k][2], e[0]), MUL(a[k][0], e[2]));
        c[k][2] = SUB(MUL(a[k][0], e[1]), MUL(a[k][1], e[0]));
        const VD s = SQRT(ADD(ADD(MUL(c[k][0], c[k][0]), MUL(c[k][1], c[k][1])), MUL(c[k][2], c[k][2])));
        const VD dot = ADD(ADD(MUL(a[k][0], a[k1][0]), MUL(a[k][1], a[k1][1])), MUL(a[k][2], a[k1][2]));
        const MASK s_pos = GT(s, SET1(0)), dot_pos = GT(dot, SET1(0));
        g[k] = DIV(BLEND(s_pos, NAME(angle)(s, dot), BLEND(dot_pos, SET1(1), SET1(0))),
                   BLEND(s_pos, s, BLEND(dot_pos, dot, SET1(1))));
    }
    VD m[3];
    for (int j = 0; j < 3; j++) m[j] = ADD(ADD(MUL(g[0], c[0][j]), MUL(g[1], c[1][j])), MUL(g[2], c[2][j]));
    const VD factor = DIV(SET1(-0.5), divisor);
    for (int i = 0; i < 3; i++) {
        const int i1 = i == 2 ? 0 : i + 1;
        ST(&w[i][first], MUL(ADD(ADD(MUL(m[0], c[i1][0]), MUL(m[1], c[i1][1])), MUL(m[2], c[i1][2])), factor));
    }
#undef IN
}
