/* The host bind kernel's plan of a cage (bind_plan.h): chunks of consecutive
 * triangles (the cage's order is kept, so every weight is summed in the
 * kernel's triangle order), each with the list of its distinct edges.  A
 * chunk is closed when the next triangle's new edges would not fit the
 * slots; cages whose neighbouring triangles come one after another (as
 * subdivision, generators and most files make them) share most edges. */
#include "host/bind_plan.h"
#include "host/host.h"
#include <stdlib.h>
#include <string.h>

typedef struct {
    int32_t from[CD_BIND_SLOTS], to[CD_BIND_SLOTS]; /* the chunk's edges as their records run */
    int count;
} chunk_edges;

/* The slot of the edge (a, b) in either direction, or -1; newest first
 * (a shared edge comes back soon). */
static int find_edge(const chunk_edges *c, int32_t a, int32_t b)
{
    for (int s = c->count - 1; s >= 0; s--)
        if ((c->from[s] == a && c->to[s] == b) || (c->from[s] == b && c->to[s] == a)) return s;
    return -1;
}

/* Edges of triangle v[0..2] not yet in the chunk (a degenerate triangle may
 * repeat one). */
static int new_edges(const chunk_edges *c, const int32_t *v)
{
    int fresh = 0;
    for (int k = 0; k < 3; k++) {
        const int32_t a = v[k], b = v[(k + 1) % 3];
        int seen = find_edge(c, a, b) >= 0;
        for (int i = 0; i < k && !seen; i++) {
            const int32_t pa = v[i], pb = v[(i + 1) % 3];
            seen = (pa == a && pb == b) || (pa == b && pb == a);
        }
        fresh += !seen;
    }
    return fresh;
}

/* Adds triangle t (record T, corners v) to the open chunk: its edges' slots
 * and signs, a record for each new edge. */
static void add_triangle(cd_host_bind_plan *p, chunk_edges *c, const float *T, const int32_t *v, int32_t t)
{
    cd_host_tri *r = &p->tris[t];
    memcpy(r->p0, T, 3 * sizeof(float));
    memcpy(r->normal, T + 18, 3 * sizeof(float));
    r->near2 = T[21];
    for (int k = 0; k < 3; k++) {
        const int32_t a = v[k], b = v[(k + 1) % 3];
        int s = find_edge(c, a, b);
        if (s < 0) {
            s = c->count++;
            c->from[s] = a, c->to[s] = b;
            float *e = p->edges + (size_t)p->edge_records++ * CD_EDGE_STRIDE;
            memcpy(e, T + 3 * k, 3 * sizeof(float));
            memcpy(e + 3, T + 3 * ((k + 1) % 3), 3 * sizeof(float));
            memcpy(e + 6, T + 9 + 3 * k, 3 * sizeof(float));
        }
        r->slot[k] = s * CD_BIND_SLOT_ROWS * CD_TILE;
        r->sign[k] = c->from[s] == a ? 0.0f : -0.0f;
        r->row[k] = v[k] * CD_TILE;
    }
}

cd_host_bind_plan *cd_host_bind_plan_create(const float *tris, const int32_t *tri_vertices, int32_t triangle_count)
{
    const size_t nt = triangle_count > 0 ? (size_t)triangle_count : 0;
    cd_host_bind_plan *p = calloc(1, sizeof *p);
    chunk_edges *c = calloc(1, sizeof *c);
    if (!p || !c) goto fail;
    p->chunk_tri = malloc((nt + 1) * sizeof *p->chunk_tri);
    p->chunk_edge = malloc((nt + 1) * sizeof *p->chunk_edge);
    p->edges = malloc((3 * nt + 1) * CD_EDGE_STRIDE * sizeof *p->edges);
    if (!p->chunk_tri || !p->chunk_edge || !p->edges) goto fail;
    if (posix_memalign((void **)&p->tris, 64, (nt + 1) * sizeof *p->tris)) {
        p->tris = NULL;
        goto fail;
    }
    for (size_t t = 0; t < nt; t++) {
        const int32_t *v = tri_vertices + 3 * t;
        if (t == 0 || c->count + new_edges(c, v) > CD_BIND_SLOTS) {
            p->chunk_tri[p->chunk_count] = (int32_t)t;
            p->chunk_edge[p->chunk_count++] = (int32_t)p->edge_records;
            c->count = 0;
        }
        add_triangle(p, c, tris + t * CD_TRI_STRIDE, v, (int32_t)t);
    }
    p->chunk_tri[p->chunk_count] = (int32_t)nt;
    p->chunk_edge[p->chunk_count] = (int32_t)p->edge_records;
    free(c);
    return p;
fail:
    free(c);
    cd_host_bind_plan_destroy(p);
    return NULL;
}

void cd_host_bind_plan_destroy(cd_host_bind_plan *p)
{
    if (!p) return;
    free(p->chunk_tri);
    free(p->chunk_edge);
    free(p->edges);
    free(p->tris);
    free(p);
}
