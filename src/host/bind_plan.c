/* The host bind kernel's plan of a cage (bind_plan.h).  The triangles keep
 * the cage's order (so every weight is summed in the kernel's triangle
 * order) and are cut into chunks of consecutive triangles whose distinct
 * vertices and edges fit the slots; each chunk lists the vertex and edge
 * records its first passes compute, each into a slot, and its triangles
 * name the slots of their corners and edges.  Cages whose neighbouring
 * triangles come one after another (as subdivision, generators and most
 * files make them) share most of both: 1.72 edge records per triangle on a
 * subdivided cage instead of 3. */
#include "host/bind_plan.h"
#include "host/host.h"
#include <stdlib.h>
#include <string.h>

/* The cage's distinct edges (unordered vertex pairs) by open addressing. */
typedef struct {
    int32_t *a, *b; /* per table entry; a == -1: empty */
    int32_t *slot;  /* per edge id (= entry): its slot in the open chunk, or -1 */
    int32_t *from;  /* per edge id: the first vertex of its record in the slot */
    size_t mask;
} edge_table;

/* The open chunk: the edge ids and vertices in its slots, in slot order
 * (each chunk hands its slots out from the first, so its first passes
 * write them in order and its triangles read recent ones). */
typedef struct {
    int32_t edge[CD_BIND_EDGE_SLOTS], edges;
    int32_t vertex[CD_BIND_VERTEX_SLOTS], vertices;
    int32_t *vertex_slot; /* per cage vertex: its slot in the open chunk, or -1 */
} chunk_state;

static size_t edge_find(const edge_table *e, int32_t a, int32_t b)
{
    if (a > b) {
        const int32_t x = a;
        a = b, b = x;
    }
    size_t h = ((size_t)(uint32_t)a * 2654435761u ^ (size_t)(uint32_t)b * 40503u) & e->mask;
    while (e->a[h] != -1 && (e->a[h] != a || e->b[h] != b)) h = (h + 1) & e->mask;
    if (e->a[h] == -1) e->a[h] = a, e->b[h] = b;
    return h;
}

static int edge_table_init(edge_table *e, size_t nt)
{
    size_t size = 16;
    while (size < 6 * nt + 16) size *= 2;
    e->mask = size - 1;
    e->a = malloc(size * sizeof *e->a);
    e->b = malloc(size * sizeof *e->b);
    e->slot = malloc(size * sizeof *e->slot);
    e->from = calloc(size, sizeof *e->from);
    if (!e->a || !e->b || !e->slot || !e->from) return -1;
    memset(e->a, 0xff, size * sizeof *e->a);
    memset(e->slot, 0xff, size * sizeof *e->slot);
    return 0;
}

static void edge_table_free(edge_table *e) { free(e->a), free(e->b), free(e->slot), free(e->from); }

/* How many of triangle v[0..2]'s edges and corners have no slot in the
 * open chunk yet (a degenerate triangle may repeat one). */
static void without_slot(edge_table *e, const chunk_state *s, const int32_t *v, int *edges, int *vertices)
{
    size_t id[3];
    *edges = *vertices = 0;
    for (int k = 0; k < 3; k++) {
        id[k] = edge_find(e, v[k], v[(k + 1) % 3]);
        int seen = e->slot[id[k]] >= 0, corner_seen = s->vertex_slot[v[k]] >= 0;
        for (int i = 0; i < k; i++) seen |= id[i] == id[k], corner_seen |= v[i] == v[k];
        *edges += !seen;
        *vertices += !corner_seen;
    }
}

/* Closes the open chunk before triangle first_tri: every slot is free
 * again.  (Keeping edges in their slots across chunks until their second
 * triangle computed 13% fewer edges on a subdivided cage, 1.50 instead of
 * 1.72 per triangle, but bound 3% slower: the triangles' reads then
 * scatter over all slots, out of L1.) */
static void close_chunk(cd_host_bind_plan *p, edge_table *e, chunk_state *s, int32_t first_tri)
{
    for (int i = 0; i < s->edges; i++) e->slot[s->edge[i]] = -1;
    for (int i = 0; i < s->vertices; i++) s->vertex_slot[s->vertex[i]] = -1;
    s->edges = s->vertices = 0;
    p->chunk_tri[p->chunk_count] = first_tri;
    p->chunk_vertex[p->chunk_count] = (int32_t)p->vertex_records;
    p->chunk_edge[p->chunk_count++] = (int32_t)p->edge_records;
}

/* Vertex v's slot in the open chunk, with a record for it if it has none
 * (position P). */
static int32_t vertex_slot(cd_host_bind_plan *p, chunk_state *s, int32_t v, const float *P)
{
    if (s->vertex_slot[v] < 0) {
        const int32_t slot = s->vertices;
        s->vertex[s->vertices++] = v;
        s->vertex_slot[v] = slot;
        cd_host_vertex *V = &p->vertices[p->vertex_records++];
        memcpy(V->p, P, 3 * sizeof(float));
        V->slot = CD_BIND_SLOT_OFFSET(slot);
    }
    return CD_BIND_SLOT_OFFSET(s->vertex_slot[v]);
}

/* Adds triangle t (record T, corners v) to the open chunk: its corners'
 * and edges' slots and signs, a record for each one without a slot. */
static void add_triangle(cd_host_bind_plan *p, edge_table *e, chunk_state *s, const float *T, const int32_t *v,
                         int32_t t)
{
    cd_host_tri *r = &p->tris[t];
    memcpy(r->normal, T + 18, 3 * sizeof(float));
    r->near2 = T[21];
    for (int k = 0; k < 3; k++) r->vslot[k] = vertex_slot(p, s, v[k], T + 3 * k);
    for (int k = 0; k < 3; k++) {
        const int32_t a = v[k], b = v[(k + 1) % 3];
        const size_t id = edge_find(e, a, b);
        if (e->slot[id] < 0) {
            const int32_t slot = CD_BIND_VERTEX_SLOTS + s->edges;
            s->edge[s->edges++] = (int32_t)id;
            e->slot[id] = slot, e->from[id] = a;
            cd_host_edge *E = &p->edges[p->edge_records++];
            memcpy(E->e, T + 9 + 3 * k, 3 * sizeof(float));
            E->a = r->vslot[k], E->b = r->vslot[(k + 1) % 3];
            E->slot = CD_BIND_SLOT_OFFSET(slot);
        }
        r->slot[k] = CD_BIND_SLOT_OFFSET(e->slot[id]);
        r->sign[k] = e->from[id] == a ? 0.0f : -0.0f;
        r->row[k] = v[k] * CD_TILE;
    }
}

cd_host_bind_plan *cd_host_bind_plan_create(const float *tris, const int32_t *tri_vertices, int32_t triangle_count)
{
    const size_t nt = triangle_count > 0 ? (size_t)triangle_count : 0;
    int32_t nv = 0;
    for (size_t i = 0; i < 3 * nt; i++)
        if (tri_vertices[i] >= nv) nv = tri_vertices[i] + 1;
    cd_host_bind_plan *p = calloc(1, sizeof *p);
    chunk_state *s = calloc(1, sizeof *s);
    edge_table e;
    memset(&e, 0, sizeof e);
    if (!p || !s || edge_table_init(&e, nt)) goto fail;
    s->vertex_slot = malloc(((size_t)nv + 1) * sizeof *s->vertex_slot);
    p->chunk_tri = malloc((nt + 1) * sizeof *p->chunk_tri);
    p->chunk_vertex = malloc((nt + 1) * sizeof *p->chunk_vertex);
    p->chunk_edge = malloc((nt + 1) * sizeof *p->chunk_edge);
    p->vertices = malloc((3 * nt + 1) * sizeof *p->vertices);
    p->edges = malloc((3 * nt + 1) * sizeof *p->edges);
    if (!s->vertex_slot || !p->chunk_tri || !p->chunk_vertex || !p->chunk_edge || !p->vertices || !p->edges) goto fail;
    if (posix_memalign((void **)&p->tris, 64, (nt + 1) * sizeof *p->tris)) {
        p->tris = NULL;
        goto fail;
    }
    memset(s->vertex_slot, 0xff, ((size_t)nv + 1) * sizeof *s->vertex_slot);
    for (size_t t = 0; t < nt; t++) {
        const int32_t *v = tri_vertices + 3 * t;
        int edges, vertices;
        without_slot(&e, s, v, &edges, &vertices);
        if (t == 0 || s->edges + edges > CD_BIND_EDGE_SLOTS || s->vertices + vertices > CD_BIND_VERTEX_SLOTS)
            close_chunk(p, &e, s, (int32_t)t);
        add_triangle(p, &e, s, tris + t * CD_TRI_STRIDE, v, (int32_t)t);
    }
    p->chunk_tri[p->chunk_count] = (int32_t)nt;
    p->chunk_vertex[p->chunk_count] = (int32_t)p->vertex_records;
    p->chunk_edge[p->chunk_count] = (int32_t)p->edge_records;
    edge_table_free(&e);
    free(s->vertex_slot);
    free(s);
    return p;
fail:
    edge_table_free(&e);
    if (s) free(s->vertex_slot);
    free(s);
    cd_host_bind_plan_destroy(p);
    return NULL;
}

void cd_host_bind_plan_destroy(cd_host_bind_plan *p)
{
    if (!p) return;
    free(p->chunk_tri);
    free(p->chunk_vertex);
    free(p->chunk_edge);
    free(p->vertices);
    free(p->edges);
    free(p->tris);
    free(p);
}
