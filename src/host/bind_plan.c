/* The host bind kernel's plan of a cage (bind_plan.h).  The triangles keep
 * the cage's order (so every weight is summed in the kernel's triangle
 * order) and are cut into chunks of consecutive triangles; each chunk lists
 * the vertex and edge records its first passes compute, each into a slot,
 * and its triangles name the slots of their corners and edges.
 *
 * A record stays in its slot for the chunks after its own until the slot
 * is wanted for another: the plan knows every vertex's and edge's uses in
 * advance, and gives up the record whose next use comes last (Belady's
 * rule, the fewest recomputations for the slots there are).  So an edge is
 * computed once where its two triangles come near each other in the order,
 * and the slots can be few enough to stay in the L1 cache with the
 * triangles' records and the weight row's lines (CD_BIND_PLAN_SLOTS).  A
 * chunk ends where a triangle's records would not fit beside those the
 * chunk's triangles read. */
#include "host/bind_plan.h"
#include "host/host.h"
#include <stdlib.h>
#include <string.h>

/* The cage's distinct edges (unordered vertex pairs) by open addressing. */
typedef struct {
    int32_t *a, *b; /* per table entry; a == -1: empty */
    size_t mask;
} edge_table;

/* The planner's state.  Items: vertex v is item v, edge entry h item
 * vertex_count + h.  Each item's uses (the triangles that read it, in
 * order, each once) are rows of a compressed list; next[i] is where its
 * next use is in that list. */
typedef struct {
    int32_t vertex_count;
    int32_t *use_start, *use, *next;
    int32_t *tri_edge; /* per triangle: its edges' items, edge k from corner k to k + 1 */
    int32_t *slot;     /* per item: the slot holding its record, or -1 */
    int32_t *from;     /* per edge item: the corner its latest record starts at */
    /* per slot: its item (-1: free), the triangle that reads it next, and
     * the same but -1 where the open chunk reads it (pinned: what eviction
     * scans) */
    int32_t holder[CD_BIND_SLOTS], next_read[CD_BIND_SLOTS], evictable[CD_BIND_SLOTS];
    int32_t free_slots[CD_BIND_SLOTS], free_count;
    int32_t done_slots[CD_BIND_SLOTS], done_count; /* records read for the last time by the open chunk */
    int32_t slots;                                 /* the budget */
    int32_t pinned_count;                          /* slots whose records the open chunk's triangles read */
} planner;

static size_t edge_find(edge_table *e, int32_t a, int32_t b)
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
    if (!e->a || !e->b) return -1;
    memset(e->a, 0xff, size * sizeof *e->a);
    return 0;
}

/* Triangle v's distinct items (corners, then its edges' items edge[];
 * a degenerate triangle may repeat one) into item[]; returns how many,
 * *corners of them corners. */
static int triangle_items(const int32_t *v, const int32_t *edge, int32_t item[6], int *corners)
{
    int n = 0;
    for (int k = 0; k < 3; k++) {
        int seen = 0;
        for (int i = 0; i < n; i++) seen |= item[i] == v[k];
        if (!seen) item[n++] = v[k];
    }
    *corners = n;
    for (int k = 0; k < 3; k++) {
        int seen = 0;
        for (int i = *corners; i < n; i++) seen |= item[i] == edge[k];
        if (!seen) item[n++] = edge[k];
    }
    return n;
}

/* Every triangle's edges' items, every item's uses in triangle order. */
static int list_uses(planner *s, edge_table *e, const int32_t *tri_vertices, size_t nt, size_t items)
{
    s->use_start = calloc(items + 1, sizeof *s->use_start);
    s->use = malloc((6 * nt + 1) * sizeof *s->use);
    s->tri_edge = malloc((3 * nt + 1) * sizeof *s->tri_edge);
    if (!s->use_start || !s->use || !s->tri_edge) return -1;
    for (size_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++)
            s->tri_edge[3 * t + k] = s->vertex_count +
                                     (int32_t)edge_find(e, tri_vertices[3 * t + k], tri_vertices[3 * t + (k + 1) % 3]);
    int32_t item[6];
    int corners;
    for (size_t t = 0; t < nt; t++) {
        const int n = triangle_items(tri_vertices + 3 * t, s->tri_edge + 3 * t, item, &corners);
        for (int i = 0; i < n; i++) s->use_start[item[i] + 1]++;
    }
    for (size_t i = 0; i < items; i++) s->use_start[i + 1] += s->use_start[i];
    memcpy(s->next, s->use_start, items * sizeof *s->next); /* the fill's cursor, then the next use */
    for (size_t t = 0; t < nt; t++) {
        const int n = triangle_items(tri_vertices + 3 * t, s->tri_edge + 3 * t, item, &corners);
        for (int i = 0; i < n; i++) s->use[s->next[item[i]]++] = (int32_t)t;
    }
    memcpy(s->next, s->use_start, items * sizeof *s->next);
    return 0;
}

/* The triangle that reads item i next (INT32_MAX: none). */
static int32_t next_use(const planner *s, int32_t i)
{
    return s->next[i] < s->use_start[i + 1] ? s->use[s->next[i]] : INT32_MAX;
}

/* A slot for item i, pinned to the open chunk: a free one, else the one
 * whose record is read again last among those the open chunk does not read. */
static int32_t take_slot(planner *s, int32_t i)
{
    int32_t slot = -1;
    if (s->free_count) slot = s->free_slots[--s->free_count];
    else {
        /* the largest key in four independent chains, then its slot */
        int32_t latest[4] = {-1, -1, -1, -1}, k = 0;
        for (; k + 4 <= s->slots; k += 4)
            for (int j = 0; j < 4; j++) latest[j] = s->evictable[k + j] > latest[j] ? s->evictable[k + j] : latest[j];
        for (; k < s->slots; k++) latest[0] = s->evictable[k] > latest[0] ? s->evictable[k] : latest[0];
        for (int j = 1; j < 4; j++) latest[0] = latest[j] > latest[0] ? latest[j] : latest[0];
        for (slot = 0; s->evictable[slot] != latest[0];) slot++;
        s->slot[s->holder[slot]] = -1;
    }
    s->holder[slot] = i;
    s->slot[i] = slot;
    s->evictable[slot] = -1;
    s->pinned_count++;
    return slot;
}

/* Closes the open chunk before triangle first_tri: the slots of records
 * it read for the last time are free. */
static void close_chunk(cd_host_bind_plan *p, planner *s, int32_t first_tri)
{
    while (s->done_count) {
        const int32_t slot = s->done_slots[--s->done_count];
        s->slot[s->holder[slot]] = -1;
        s->holder[slot] = -1;
        s->free_slots[s->free_count++] = slot;
    }
    for (int32_t k = 0; k < s->slots; k++) s->evictable[k] = s->next_read[k];
    s->pinned_count = 0;
    p->chunk_tri[p->chunk_count] = first_tri;
    p->chunk_vertex[p->chunk_count] = (int32_t)p->vertex_records;
    p->chunk_edge[p->chunk_count++] = (int32_t)p->edge_records;
}

/* Pins the items of the triangle already in slots to the open chunk;
 * returns how many of its items have none. */
static int pin_resident(planner *s, const int32_t *item, int n)
{
    int missing = 0;
    for (int i = 0; i < n; i++) {
        const int32_t slot = s->slot[item[i]];
        if (slot < 0) missing++;
        else if (s->evictable[slot] >= 0) s->evictable[slot] = -1, s->pinned_count++;
    }
    return missing;
}

/* Triangle t (record T, corners v) into the open chunk, or into a new one
 * where its records do not fit beside the open chunk's: records for its
 * corners and edges without one in a slot, its record's slots and signs. */
static void add_triangle(cd_host_bind_plan *p, planner *s, const float *T, const int32_t *v, int32_t t)
{
    const int32_t *edge = s->tri_edge + 3 * (size_t)t;
    int32_t item[6];
    int corners;
    const int n = triangle_items(v, edge, item, &corners);
    if (t == 0 || pin_resident(s, item, n) > s->slots - s->pinned_count) {
        close_chunk(p, s, t);
        pin_resident(s, item, n);
    }
    cd_host_tri *r = &p->tris[t];
    memcpy(r->normal, T + 18, 3 * sizeof(float));
    r->near2 = T[21];
    for (int k = 0; k < 3; k++) {
        if (s->slot[v[k]] < 0) {
            cd_host_vertex *V = &p->vertices[p->vertex_records++];
            memcpy(V->p, T + 3 * k, 3 * sizeof(float));
            V->slot = CD_BIND_SLOT_OFFSET(take_slot(s, v[k]));
        }
        r->vslot[k] = CD_BIND_SLOT_OFFSET(s->slot[v[k]]);
        r->row[k] = v[k] * CD_TILE;
    }
    for (int k = 0; k < 3; k++) {
        const int32_t a = v[k], id = edge[k];
        if (s->slot[id] < 0) {
            cd_host_edge *E = &p->edges[p->edge_records++];
            memcpy(E->e, T + 9 + 3 * k, 3 * sizeof(float));
            E->a = r->vslot[k], E->b = r->vslot[(k + 1) % 3];
            E->slot = CD_BIND_SLOT_OFFSET(take_slot(s, id));
            s->from[id - s->vertex_count] = a;
        }
        r->slot[k] = CD_BIND_SLOT_OFFSET(s->slot[id]);
        r->sign[k] = s->from[id - s->vertex_count] == a ? 0.0f : -0.0f;
    }
    for (int i = 0; i < n; i++) { /* past t */
        const int32_t slot = s->slot[item[i]];
        s->next[item[i]]++;
        s->next_read[slot] = next_use(s, item[i]);
        if (s->next_read[slot] == INT32_MAX) s->done_slots[s->done_count++] = slot;
    }
}

cd_host_bind_plan *cd_host_bind_plan_create_with(const float *tris, const int32_t *tri_vertices, int32_t triangle_count,
                                                 int32_t slots)
{
    const size_t nt = triangle_count > 0 ? (size_t)triangle_count : 0;
    int32_t nv = 0;
    for (size_t i = 0; i < 3 * nt; i++)
        if (tri_vertices[i] >= nv) nv = tri_vertices[i] + 1;
    cd_host_bind_plan *p = calloc(1, sizeof *p);
    planner *s = calloc(1, sizeof *s);
    edge_table e;
    memset(&e, 0, sizeof e);
    if (!p || !s || edge_table_init(&e, nt)) goto fail;
    const size_t items = (size_t)nv + e.mask + 1;
    s->vertex_count = nv;
    s->slots = slots < 6 ? 6 : slots > CD_BIND_SLOTS ? CD_BIND_SLOTS : slots; /* a triangle's six records fit */
    s->next = malloc(items * sizeof *s->next);
    s->slot = malloc(items * sizeof *s->slot);
    s->from = malloc((e.mask + 1) * sizeof *s->from);
    p->chunk_tri = malloc((nt + 1) * sizeof *p->chunk_tri);
    p->chunk_vertex = malloc((nt + 1) * sizeof *p->chunk_vertex);
    p->chunk_edge = malloc((nt + 1) * sizeof *p->chunk_edge);
    p->vertices = malloc((3 * nt + 1) * sizeof *p->vertices);
    p->edges = malloc((3 * nt + 1) * sizeof *p->edges);
    if (!s->next || !s->slot || !s->from || !p->chunk_tri || !p->chunk_vertex || !p->chunk_edge || !p->vertices ||
        !p->edges || list_uses(s, &e, tri_vertices, nt, items))
        goto fail;
    if (posix_memalign((void **)&p->tris, 64, (nt + 1) * sizeof *p->tris)) {
        p->tris = NULL;
        goto fail;
    }
    memset(s->slot, 0xff, items * sizeof *s->slot);
    for (int32_t k = 0; k < s->slots; k++) {
        s->holder[k] = s->next_read[k] = s->evictable[k] = -1;
        s->free_slots[s->free_count++] = s->slots - 1 - k;
    }
    for (size_t t = 0; t < nt; t++) add_triangle(p, s, tris + t * CD_TRI_STRIDE, tri_vertices + 3 * t, (int32_t)t);
    p->chunk_tri[p->chunk_count] = (int32_t)nt;
    p->chunk_vertex[p->chunk_count] = (int32_t)p->vertex_records;
    p->chunk_edge[p->chunk_count] = (int32_t)p->edge_records;
    p->slots = s->slots;
    goto done;
fail:
    cd_host_bind_plan_destroy(p);
    p = NULL;
done:
    free(e.a), free(e.b);
    if (s) free(s->use_start), free(s->use), free(s->tri_edge), free(s->next), free(s->slot), free(s->from);
    free(s);
    return p;
}

cd_host_bind_plan *cd_host_bind_plan_create(const float *tris, const int32_t *tri_vertices, int32_t triangle_count)
{
    return cd_host_bind_plan_create_with(tris, tri_vertices, triangle_count, CD_BIND_PLAN_SLOTS);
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
