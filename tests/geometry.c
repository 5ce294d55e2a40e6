/* Generated test geometry: cube and icospheres. */
#include "geometry.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

test_mesh geom_cube(void)
{
    static const int32_t tris[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    test_mesh m = {8, 12, malloc(sizeof(double) * 24), malloc(sizeof(int32_t) * 36)};
    for (int i = 0; i < 8; i++) {
        m.v[3 * i] = (i & 1) ? 1 : -1;
        m.v[3 * i + 1] = (i & 2) ? 1 : -1;
        m.v[3 * i + 2] = (i & 4) ? 1 : -1;
    }
    memcpy(m.t, tris, sizeof tris);
    return m;
}

test_mesh geom_sliver_cube(double h)
{
    test_mesh m = geom_cube();
    static const int32_t top[4][3] = {{4, 5, 8}, {5, 7, 8}, {7, 6, 8}, {6, 4, 8}};
    test_mesh s = {9, 14, malloc(sizeof(double) * 27), malloc(sizeof(int32_t) * 42)};
    memcpy(s.v, m.v, sizeof(double) * 24);
    s.v[24] = 0, s.v[25] = -1 + h, s.v[26] = 1;
    int32_t k = 0;
    for (int32_t t = 0; t < m.nt; t++)
        if (!(m.v[3 * m.t[3 * t] + 2] > 0 && m.v[3 * m.t[3 * t + 1] + 2] > 0 && m.v[3 * m.t[3 * t + 2] + 2] > 0))
            memcpy(s.t + 3 * k++, m.t + 3 * t, sizeof(int32_t) * 3);
    memcpy(s.t + 3 * k, top, sizeof top);
    geom_free(&m);
    return s;
}

static int32_t midpoint(test_mesh *m, int32_t *keys, int32_t *vals, int32_t *count, int32_t a, int32_t b)
{
    int32_t lo = a < b ? a : b, hi = a < b ? b : a;
    for (int32_t i = 0; i < *count; i++)
        if (keys[2 * i] == lo && keys[2 * i + 1] == hi) return vals[i];
    double *p = m->v + 3 * m->nv;
    double len = 0;
    for (int j = 0; j < 3; j++) {
        p[j] = 0.5 * (m->v[3 * a + j] + m->v[3 * b + j]);
        len += p[j] * p[j];
    }
    for (int j = 0; j < 3; j++) p[j] /= sqrt(len);
    keys[2 * *count] = lo;
    keys[2 * *count + 1] = hi;
    vals[*count] = m->nv;
    (*count)++;
    return m->nv++;
}

test_mesh geom_icosphere(int levels)
{
    const double g = (1 + sqrt(5.0)) / 2;
    const double base[12][3] = {{-1, g, 0},  {1, g, 0},  {-1, -g, 0}, {1, -g, 0}, {0, -1, g},  {0, 1, g},
                                {0, -1, -g}, {0, 1, -g}, {g, 0, -1},  {g, 0, 1},  {-g, 0, -1}, {-g, 0, 1}};
    const int32_t faces[20][3] = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                  {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                  {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    int32_t ntf = 20;
    for (int l = 0; l < levels; l++) ntf *= 4;
    int32_t nvf = ntf / 2 + 2;
    test_mesh m = {12, 20, malloc(sizeof(double) * 3 * (size_t)nvf), malloc(sizeof(int32_t) * 3 * (size_t)ntf)};
    for (int i = 0; i < 12; i++) {
        double len = sqrt(base[i][0] * base[i][0] + base[i][1] * base[i][1] + base[i][2] * base[i][2]);
        for (int j = 0; j < 3; j++) m.v[3 * i + j] = base[i][j] / len;
    }
    memcpy(m.t, faces, sizeof faces);
    for (int l = 0; l < levels; l++) {
        int32_t *nt = malloc(sizeof(int32_t) * 12 * (size_t)m.nt);
        int32_t *keys = malloc(sizeof(int32_t) * 3 * (size_t)m.nt), *vals = malloc(sizeof(int32_t) * 3 * (size_t)m.nt);
        int32_t count = 0, f2 = 0;
        for (int32_t f = 0; f < m.nt; f++) {
            int32_t a = m.t[3 * f], b = m.t[3 * f + 1], c = m.t[3 * f + 2];
            int32_t ab = midpoint(&m, keys, vals, &count, a, b), bc = midpoint(&m, keys, vals, &count, b, c);
            int32_t ca = midpoint(&m, keys, vals, &count, c, a);
            int32_t q[4][3] = {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}};
            memcpy(nt + 3 * f2, q, sizeof q);
            f2 += 4;
        }
        free(keys);
        free(vals);
        memcpy(m.t, nt, sizeof(int32_t) * 3 * (size_t)f2);
        free(nt);
        m.nt = f2;
    }
    return m;
}

void geom_free(test_mesh *m)
{
    free(m->v);
    free(m->t);
    m->v = NULL;
    m->t = NULL;
}

double geom_random(unsigned *state, double lo, double hi)
{
    *state = *state * 1103515245u + 12345u;
    return lo + (hi - lo) * (double)((*state >> 8) & 0xffffff) / 16777216.0;
}

test_mesh geom_prism_cage(int sides, double radius, double half_height)
{
    test_mesh m = {2 * sides + 2, 4 * sides, malloc(sizeof(double) * 3 * (size_t)(2 * sides + 2)),
                   malloc(sizeof(int32_t) * 12 * (size_t)sides)};
    for (int i = 0; i < sides; i++)
        for (int k = 0; k < 2; k++) {
            double a = 2 * 3.14159265358979323846 * i / sides;
            double *p = m.v + 3 * (2 * i + k);
            p[0] = radius * cos(a);
            p[1] = radius * sin(a);
            p[2] = k ? half_height : -half_height;
        }
    int32_t bottom = 2 * sides, top = 2 * sides + 1;
    m.v[3 * bottom] = m.v[3 * bottom + 1] = 0;
    m.v[3 * bottom + 2] = -half_height;
    m.v[3 * top] = m.v[3 * top + 1] = 0;
    m.v[3 * top + 2] = half_height;
    int32_t *t = m.t;
    for (int i = 0; i < sides; i++) {
        int32_t a = 2 * i, b = 2 * ((i + 1) % sides), a1 = a + 1, b1 = b + 1;
        int32_t q[4][3] = {{a, b, b1}, {a, b1, a1}, {bottom, b, a}, {top, a1, b1}};
        memcpy(t + 12 * i, q, sizeof q);
    }
    return m;
}

test_mesh geom_subdivide(test_mesh in, int levels)
{
    test_mesh m = in;
    for (int l = 0; l < levels; l++) {
        int32_t nt = m.nt * 4, nvmax = m.nv + m.nt * 3;
        test_mesh o = {m.nv, nt, malloc(sizeof(double) * 3 * (size_t)nvmax), malloc(sizeof(int32_t) * 3 * (size_t)nt)};
        memcpy(o.v, m.v, sizeof(double) * 3 * (size_t)m.nv);
        /* edge -> midpoint through a sorted list of (lo, hi, index) */
        int32_t *keys = malloc(sizeof(int32_t) * 3 * (size_t)m.nt * 3);
        int32_t nk = 0, f2 = 0;
        for (int32_t f = 0; f < m.nt; f++) {
            int32_t mid[3];
            for (int k = 0; k < 3; k++) {
                int32_t a = m.t[3 * f + k], b = m.t[3 * f + (k + 1) % 3];
                int32_t lo = a < b ? a : b, hi = a < b ? b : a, found = -1;
                for (int32_t i = nk - 1; i >= 0 && found < 0; i--)
                    if (keys[3 * i] == lo && keys[3 * i + 1] == hi) found = keys[3 * i + 2];
                if (found < 0) {
                    found = o.nv++;
                    for (int j = 0; j < 3; j++) o.v[3 * found + j] = 0.5 * (m.v[3 * a + j] + m.v[3 * b + j]);
                    keys[3 * nk] = lo;
                    keys[3 * nk + 1] = hi;
                    keys[3 * nk + 2] = found;
                    nk++;
                }
                mid[k] = found;
            }
            int32_t a = m.t[3 * f], b = m.t[3 * f + 1], c = m.t[3 * f + 2];
            int32_t q[4][3] = {{a, mid[0], mid[2]}, {b, mid[1], mid[0]}, {c, mid[2], mid[1]}, {mid[0], mid[1], mid[2]}};
            memcpy(o.t + 3 * f2, q, sizeof q);
            f2 += 4;
        }
        free(keys);
        if (l > 0) geom_free(&m);
        m = o;
    }
    if (levels == 0) {
        test_mesh c = {in.nv, in.nt, malloc(sizeof(double) * 3 * (size_t)in.nv),
                       malloc(sizeof(int32_t) * 3 * (size_t)in.nt)};
        memcpy(c.v, in.v, sizeof(double) * 3 * (size_t)in.nv);
        memcpy(c.t, in.t, sizeof(int32_t) * 3 * (size_t)in.nt);
        return c;
    }
    return m;
}
