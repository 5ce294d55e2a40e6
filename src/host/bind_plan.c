/* The host bind kernel's plan of a cage (bind_plan.h).  The triangles keep
 * the cage's order (so every weight is summed in the kernel's triangle
 * order) and are cut into chunks of consecutive triangles whose distinct
 * edges fit the slots; each chunk lists the edge records its first pass
 * computes, each into a slot, and its triangles name the slots of their
 * three edges.  Cages whose neighbouring triangles come one after another
 * (as subdivision, generators and most files make them) share most edges:
 * 1.72 records per triangle on a subdivided cage instead of 3. */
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

typedef struct {
    int32_t edge[CD_BIND_SLOTS]; /* the edge id in each slot, or -1 */
    int32_t free_list[CD_BIND_SLOTS], free_count;

} slot_state;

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

/* Edges of triangle v[0..2] without a slot (a degenerate triangle may
 * repeat one). */
static int edges_without_slot(edge_table *e, const int32_t *v)
{
    size_t id[3];
    int fresh = 0;
    for (int k = 0; k < 3; k++) {
        id[k] = edge_find(e, v[k], v[(k + 1) % 3]);
        int seen = e->slot[id[k]] >= 0;
        for (int i = 0; i < k && !seen; i++) seen = id[i] == id[k];
        fresh += !seen;
    }
    return fresh;
}

/* The slots of a tile: all free, no edge in any. */
static void slots_init(slot_state *s)
{
    memset(s, 0, sizeof *s);
    for (int i = 0; i < CD_BIND_SLOTS; i++) s->edge[i] = -1, s->free_list[i] = CD_BIND_SLOTS - 1 - i;
    s->free_count = CD_BIND_SLOTS;
}

/* Closes the open chunk before triangle first_tri: every slot is free
 * again, so the next chunk's first pass writes its slots in order and its
 * triangles read recent ones.  (Keeping edges in their slots across chunks
 * until their second triangle computed 13% fewer edges on a subdivided
 * cage, 1.50 instead of 1.72 per triangle, but bound 3% slower: the
 * triangles' reads then scatter over all slots, out of L1.) */
static void close_chunk(cd_host_bind_plan *p, edge_table *e, slot_state *s, int32_t first_tri)
{
    for (int i = 0; i < CD_BIND_SLOTS; i++)
        if (s->edge[i] >= 0) e->slot[s->edge[i]] = -1;
    slots_init(s);
    p->chunk_tri[p->chunk_count] = first_tri;
    p->chunk_edge[p->chunk_count++] = (int32_t)p->edge_records;
}

/* Adds triangle t (record T, corners v) to the open chunk: its edges'
 * slots and signs, a record for each edge without a slot. */
static void add_triangle(cd_host_bind_plan *p, edge_table *e, slot_state *s, const float *T, const int32_t *v,
                         int32_t t)
{
    cd_host_tri *r = &p->tris[t];
    memcpy(r->p0, T, 3 * sizeof(float));
    memcpy(r->normal, T + 18, 3 * sizeof(float));
    r->near2 = T[21];
    for (int k = 0; k < 3; k++) {
        const int32_t a = v[k], b = v[(k + 1) % 3];
        const size_t id = edge_find(e, a, b);
        if (e->slot[id] < 0) {
            const int32_t slot = s->free_list[--s->free_count];
            e->slot[id] = slot, e->from[id] = a;
            s->edge[slot] = (int32_t)id;
            p->record_slot[p->edge_records] = slot;
            float *E = p->edges + (size_t)p->edge_records++ * CD_EDGE_STRIDE;
            memcpy(E, T + 3 * k, 3 * sizeof(float));
            memcpy(E + 3, T + 3 * ((k + 1) % 3), 3 * sizeof(float));
            memcpy(E + 6, T + 9 + 3 * k, 3 * sizeof(float));
        }
        const int32_t slot = e->slot[id];
        r->slot[k] = slot * CD_BIND_SLOT_ROWS * CD_TILE;
        r->sign[k] = e->from[id] == a ? 0.0f : -0.0f;
        r->row[k] = v[k] * CD_TILE;
    }
}

cd_host_bind_plan *cd_host_bind_plan_create(const float *tris, const int32_t *tri_vertices, int32_t triangle_count)
{
    const size_t nt = triangle_count > 0 ? (size_t)triangle_count : 0;
    cd_host_bind_plan *p = calloc(1, sizeof *p);
    slot_state *s = malloc(sizeof *s);
    edge_table e;
    memset(&e, 0, sizeof e);
    if (!p || !s || edge_table_init(&e, nt)) goto fail;
    p->chunk_tri = malloc((nt + 1) * sizeof *p->chunk_tri);
    p->chunk_edge = malloc((nt + 1) * sizeof *p->chunk_edge);
    p->edges = malloc((3 * nt + 1) * CD_EDGE_STRIDE * sizeof *p->edges);
    p->record_slot = malloc((3 * nt + 1) * sizeof *p->record_slot);
    if (!p->chunk_tri || !p->chunk_edge || !p->edges || !p->record_slot) goto fail;
    if (posix_memalign((void **)&p->tris, 64, (nt + 1) * sizeof *p->tris)) {
        p->tris = NULL;
        goto fail;
    }
    slots_init(s);
    for (size_t t = 0; t < nt; t++) {
        const int32_t *v = tri_vertices + 3 * t;
        if (t == 0 || s->free_count < edges_without_slot(&e, v)) close_chunk(p, &e, s, (int32_t)t);
        add_triangle(p, &e, s, tris + t * CD_TRI_STRIDE, v, (int32_t)t);
    }
    p->chunk_tri[p->chunk_count] = (int32_t)nt;
    p->chunk_edge[p->chunk_count] = (int32_t)p->edge_records;
    edge_table_free(&e);
    free(s);
    return p;
fail:
    edge_table_free(&e);
    free(s);
    cd_host_bind_plan_destroy(p);
    return NULL;
}

void cd_host_bind_plan_destroy(cd_host_bind_plan *p)
{
    if (!p) return;
    free(p->chunk_tri);
    free(p->chunk_edge);
    free(p->edges);
    free(p->record_slot);
    free(p->tris);
    free(p);
}
