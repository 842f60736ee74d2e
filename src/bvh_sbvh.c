/*
 * bvh_sbvh.c — the binary BVH builder for ISECT_BUILD_HIGH: binned SAH with
 * spatial splits after Stich, Friedrich, Dietrich, "Spatial Splits in
 * Bounding Volume Hierarchies" (HPG 2009).
 *
 * At each node the builder evaluates the binned object split (centroid
 * bins, as bvh_sah.c does) and, when the boxes of that split's two children
 * overlap by more than ALPHA of the root's surface area (the paper's test),
 * a spatial split: the node box is cut into SPATIAL_BINS slabs along each
 * axis (but thin ones, see SPATIAL_MIN_EXTENT), every triangle reference is chopped into the slabs it crosses (the
 * bounds of the triangle clipped to the slab, intersected with the
 * reference's box), and the SAH of each slab boundary is computed from the
 * entry and exit counts.  A triangle crossing the chosen plane becomes two
 * references, one per side, unless the paper's reference unsplitting finds
 * that putting it whole on one side is cheaper.  Spheres and user
 * primitives are never cut: in a spatial split they go whole to the side of
 * their centroid (they still take part in object splits as usual).
 *
 * Budget: the references may grow to max_refs in total.  Each node carries
 * a cap on its subtree's references; a spatial split is taken only when its
 * two children fit under the cap, and the remaining headroom is shared
 * between the children in proportion to their sizes (so the tree does not
 * depend on the order nodes are built in).  Depth: as in bvh_sah.c, below
 * level ISECT_BVH_SAH_LEVELS every split is an object median, which halves
 * the count; the total is at most 2^31 - 1 references, so leaves stay
 * within ISECT_BVH_MAX_DEPTH levels.  No child is ever empty: a spatial
 * split that would leave one side empty is dropped for the object split.
 *
 * Small subtrees: a subtree of fewer than SBVH_BINNED_BELOW (1024)
 * references, or of fewer than 1/64 of the primitives in a smaller scene
 * (so that small scenes still get spatial splits in their top six levels),
 * is handed to bvh_sah.c's binned SAH builder (isect__bvh_sah_subtree: 32
 * centroid bins, exact SAH below 16 references, no spatial splits);
 * ISECT_SBVH_BINNED_BELOW in the environment sets another size, 0 for
 * none.
 * Spatial splits pay off near the top, where big triangles cross many
 * nodes; measured in one process against spatial splits at every node
 * (2026-12-13, `isect bench --quality high --b-env
 * ISECT_SBVH_BINNED_BELOW=0`, BENCHMARKS.md "Spatial splits"), the
 * handoff at 1024 made the build 2.0-3.9x faster (Crytek Sponza 847 ->
 * 344 ms, dragon 3.4 -> 1.6 s, bunny 363 -> 93 ms, one thread), with
 * fewer references (Sponza 64.9 -> 59.5 bytes per triangle), and traced
 * -4..+7% against it (Sponza shadow +6-7%, primary -4%, diffuse -1..-4%;
 * bunny and dragon -3..+4%).
 *
 * Threads: the top (subtrees of more than task_max references) is built on
 * the calling thread, the subtrees below it as tasks on the build threads;
 * every split depends only on the subtree's references, so the tree is the
 * same for any thread count.
 *
 * Why the clipped boxes are conservative: bvh_clip.c, which both
 * spatial-split builders use.
 *
 * Duplicates: a triangle may sit in several leaves.  Every reference of it
 * tests the same corners, so the traversal (binary or the wide collapse,
 * which may even put two of them in one block) finds the same hit several
 * times, and the tie rule (smaller t, then ids) leaves the answer as the
 * scan's.
 */
#include "bvh_build.h"

#include <stdlib.h>

#define OBJECT_BINS 64
#define SPATIAL_BINS 16
/* spatial splits are evaluated on the axes where the node is at least this
 * fraction of its longest extent (a thin axis would chop every triangle
 * into many slabs for splits that hardly ever win) */
#define SPATIAL_MIN_EXTENT 0.25
/* spatial splits are tried when the object split's children overlap by
 * more than this fraction of the root's surface area (the paper's alpha) */
#define ALPHA 1e-5

typedef struct obin {
    bbox b;
    uint32_t n;
} obin;

typedef struct sbin {
    bbox b;
    uint32_t enter, exit;
} sbin;

/* subtrees of at most max(n / 32, this) references are built as tasks */
#define SBVH_TASK_MIN ((size_t)4096)
/* subtrees of fewer than min(this, count / 64) references are built by
 * bvh_sah.c without spatial splits (see the file comment) */
#define SBVH_BINNED_BELOW ((size_t)1024)

typedef struct sbvh_ctx {
    const isect_scene *s;
    const isect_allocator *alloc;
    unsigned max_leaf;
    double root_area;
    /* output: leaf references in leaf order, and the nodes */
    isect_prim_ref *out;
    size_t out_used, out_cap;
    isect_bvh_node *nodes;
    size_t node_used, node_cap;
    /* the references being split: a subtree allowed cap references owns
     * pool[base, base + cap), its children the two parts of that range
     * (so splitting allocates nothing); scratch holds a spatial split's
     * output before it is placed */
    isect_prim_ref *pool, *scratch;
    /* the calling thread's context stops at subtrees of at most task_max
     * references and records them as tasks (NULL in a task's context) */
    struct sbvh_task *tasks;
    size_t task_count, task_cap, task_max;
    /* subtrees of fewer references are built by bvh_sah.c's binned SAH,
     * without spatial splits (0: never) */
    size_t binned_below;
    bool oom;
} sbvh_ctx;

/* A subtree built on its own (possibly on another thread) into its own
 * node and output arrays, sized in the calling thread to its bounds (at
 * most cap leaves and cap - 1 interior nodes, cap references). */
typedef struct sbvh_task {
    uint32_t slot; /* its root's node in the top array */
    size_t base, n, cap;
    unsigned level;
    sbvh_ctx ctx;  /* its own nodes (root in slot 0) and leaf references */
} sbvh_task;

/* ------------------------------------------------------------ helpers */

static bool is_triangle(const sbvh_ctx *c, const isect_prim_ref *r)
{
    return c->s->geoms[r->geom_id].kind == ISECT_GEOM_TRIANGLES;
}

static inline double dmin(double a, double b) { return a < b ? a : b; }
static inline double dmax(double a, double b) { return a > b ? a : b; }

/* centroid bin: the same double arithmetic for binning and partitioning */
static unsigned obin_of(const isect_prim_ref *r, int a, double lo, double scale, unsigned nb)
{
    double f = ((double)(0.5f * clamp_half(r->lo[a]) + 0.5f * clamp_half(r->hi[a])) - lo) * scale;
    if (!(f > 0.0))
        return 0;
    if (!(f < (double)(nb - 1)))
        return nb - 1;
    return (unsigned)f;
}

/* spatial bin of a coordinate on a slab grid lo + k * w */
static unsigned sbin_of(double x, double lo, double inv_w, unsigned nb)
{
    double f = (x - lo) * inv_w;
    if (!(f > 0.0))
        return 0;
    if (!(f < (double)(nb - 1)))
        return nb - 1;
    return (unsigned)f;
}

/* the total order of the median split: centroid on the axis, then ids (two
 * references of one primitive never share a node: they come from the two
 * sides of one cut) */
static bool ref_less(const isect_prim_ref *a, const isect_prim_ref *b, int axis)
{
    float ca = 0.5f * clamp_half(a->lo[axis]) + 0.5f * clamp_half(a->hi[axis]);
    float cb = 0.5f * clamp_half(b->lo[axis]) + 0.5f * clamp_half(b->hi[axis]);
    if (ca != cb)
        return ca < cb;
    if (a->geom_id != b->geom_id)
        return a->geom_id < b->geom_id;
    return a->prim_id < b->prim_id;
}

static void sift_down(isect_prim_ref *r, size_t i, size_t n, int axis)
{
    for (;;) {
        size_t c = 2 * i + 1;
        if (c >= n)
            return;
        if (c + 1 < n && ref_less(&r[c], &r[c + 1], axis))
            c++;
        if (!ref_less(&r[i], &r[c], axis))
            return;
        isect_prim_ref t = r[i];
        r[i] = r[c];
        r[c] = t;
        i = c;
    }
}

/* heap sort by ref_less: O(n log n), no recursion, no global state */
static void sort_refs(isect_prim_ref *r, size_t n, int axis)
{
    if (n < 2)
        return;
    for (size_t i = n / 2; i-- > 0;)
        sift_down(r, i, n, axis);
    for (size_t e = n - 1; e > 0; e--) {
        isect_prim_ref t = r[0];
        r[0] = r[e];
        r[e] = t;
        sift_down(r, 0, e, axis);
    }
}

/* ------------------------------------------------------------- output */

static uint32_t new_pair(sbvh_ctx *c)
{
    if (c->oom)
        return 0;
    uint32_t i = isect__bvh_node_pair(c->alloc, &c->nodes, &c->node_used, &c->node_cap);
    c->oom = i == 0;
    return i;
}

static void make_leaf(sbvh_ctx *c, uint32_t slot, const isect_prim_ref *refs, size_t n)
{
    if (!isect__grow_array(c->alloc, (void **)&c->out, &c->out_cap, c->out_used, c->out_used + n,
                           sizeof *c->out)) {
        c->oom = true;
        return;
    }
    memcpy(c->out + c->out_used, refs, n * sizeof *refs);
    c->nodes[slot].index = (uint32_t)c->out_used;
    c->nodes[slot].count = (uint32_t)n;
    c->out_used += n;
}

/* ---------------------------------------------------------- splitting */

typedef struct obj_split {
    int axis; /* -1: none */
    unsigned plane, nbins;
    double lo, scale;
    double cost; /* A(L) nL + A(R) nR */
    bbox lb, rb;
} obj_split;

static void eval_object(const isect_prim_ref *refs, size_t n, const bbox *cb, obj_split *o)
{
    o->axis = -1;
    o->cost = INFINITY;
    unsigned nb = n < OBJECT_BINS ? (n < 4 ? 4 : (unsigned)n) : OBJECT_BINS;
    obin bins[OBJECT_BINS];
    double right[OBJECT_BINS];
    bbox rbox[OBJECT_BINS];
    size_t best_imb = SIZE_MAX;
    for (int a = 0; a < 3; a++) {
        if (!(cb->hi[a] > cb->lo[a]))
            continue;
        double lo = cb->lo[a], scale = (double)nb * (1.0 - 1e-9) / ((double)cb->hi[a] - lo);
        for (unsigned i = 0; i < nb; i++) {
            box_empty(&bins[i].b);
            bins[i].n = 0;
        }
        for (size_t i = 0; i < n; i++) {
            obin *b = &bins[obin_of(&refs[i], a, lo, scale, nb)];
            b->n++;
            box_grow(&b->b, refs[i].lo, refs[i].hi);
        }
        bbox acc;
        box_empty(&acc);
        size_t cnt = 0;
        for (unsigned p = nb - 1; p >= 1; p--) {
            box_union(&acc, &bins[p].b);
            cnt += bins[p].n;
            right[p] = cnt ? box_area(&acc) * (double)cnt : -1.0;
            rbox[p] = acc;
        }
        box_empty(&acc);
        cnt = 0;
        for (unsigned p = 1; p < nb; p++) {
            box_union(&acc, &bins[p - 1].b);
            cnt += bins[p - 1].n;
            if (cnt == 0 || right[p] < 0.0)
                continue;
            double cost = box_area(&acc) * (double)cnt + right[p];
            size_t imb = cnt > n - cnt ? 2 * cnt - n : n - 2 * cnt;
            if (cost < o->cost || (cost == o->cost && imb < best_imb)) {
                best_imb = imb;
                o->cost = cost;
                o->axis = a;
                o->plane = p;
                o->nbins = nb;
                o->lo = lo;
                o->scale = scale;
                o->lb = acc;
                o->rb = rbox[p];
            }
        }
    }
}

typedef struct sp_split {
    int axis; /* -1: none */
    unsigned plane;
    double lo, w;
    double cost;
    bbox lb, rb;
    size_t nl, nr;
} sp_split;

/* bins a reference enters and leaves on an axis, with the chopped bounds
 * grown into the bins; non-triangles: the centroid's bin, whole box */
static void bin_spatial(const sbvh_ctx *c, const isect_prim_ref *r, int a, double lo, double w, sbin *bins,
                        unsigned nb)
{
    const double inv = 1.0 / w;
    if (!is_triangle(c, r)) {
        double ce = 0.5 * (double)clamp_half(r->lo[a]) + 0.5 * (double)clamp_half(r->hi[a]);
        unsigned k = sbin_of(ce, lo, inv, nb);
        box_grow(&bins[k].b, r->lo, r->hi);
        bins[k].enter++;
        bins[k].exit++;
        return;
    }
    unsigned k0 = sbin_of(r->lo[a], lo, inv, nb), k1 = sbin_of(r->hi[a], lo, inv, nb);
    if (k0 == k1) {
        box_grow(&bins[k0].b, r->lo, r->hi);
        bins[k0].enter++;
        bins[k0].exit++;
        return;
    }
    /* The chopping only estimates the split's cost (the split itself clips
     * conservatively, see do_spatial), so it is done the cheap way: the
     * corners sorted along the axis, each slab's piece bounded by the
     * corners inside it and the two points where each slab plane crosses
     * the triangle's boundary (computed once per plane), clamped to the
     * reference's box. */
    double v[3][3];
    isect__ref_corners(c->s, r, v);
    const double *p[3] = {v[0], v[1], v[2]};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2 - i; j++)
            if (p[j][a] > p[j + 1][a]) {
                const double *t = p[j];
                p[j] = p[j + 1];
                p[j + 1] = t;
            }
    unsigned first = nb, last = 0;
    double prev[2][3] = {{0.0}}; /* the crossing points of the slab's lower plane */
    bool have_prev = false;
    for (unsigned k = k0; k <= k1; k++) {
        double lo_p[3], hi_p[3];
        for (int d = 0; d < 3; d++)
            lo_p[d] = INFINITY, hi_p[d] = -INFINITY;
        const double s0 = k == k0 ? -INFINITY : lo + (double)k * w;
        const double s1 = k == k1 ? INFINITY : lo + (double)(k + 1) * w;
        bool any = false;
        for (int i = 0; i < 3; i++)
            if (p[i][a] >= s0 && p[i][a] <= s1) {
                any = true;
                for (int d = 0; d < 3; d++)
                    lo_p[d] = dmin(lo_p[d], p[i][d]), hi_p[d] = dmax(hi_p[d], p[i][d]);
            }
        if (have_prev) {
            any = true;
            for (int e = 0; e < 2; e++)
                for (int d = 0; d < 3; d++)
                    lo_p[d] = dmin(lo_p[d], prev[e][d]), hi_p[d] = dmax(hi_p[d], prev[e][d]);
        }
        have_prev = false;
        if (k < k1 && s1 > p[0][a] && s1 < p[2][a]) {
            /* the upper plane crosses the long edge p0-p2 and one short one */
            const double *q0 = s1 <= p[1][a] ? p[0] : p[1], *q1 = s1 <= p[1][a] ? p[1] : p[2];
            const double t0 = (s1 - p[0][a]) / (p[2][a] - p[0][a]), t1 = (s1 - q0[a]) / (q1[a] - q0[a]);
            for (int d = 0; d < 3; d++) {
                prev[0][d] = p[0][d] + t0 * (p[2][d] - p[0][d]);
                prev[1][d] = q0[d] + t1 * (q1[d] - q0[d]);
            }
            have_prev = true;
            any = true;
            for (int e = 0; e < 2; e++)
                for (int d = 0; d < 3; d++)
                    lo_p[d] = dmin(lo_p[d], prev[e][d]), hi_p[d] = dmax(hi_p[d], prev[e][d]);
        }
        if (!any)
            continue;
        bbox piece;
        bool empty = false;
        for (int d = 0; d < 3; d++) {
            piece.lo[d] = (float)dmax(lo_p[d], r->lo[d]);
            piece.hi[d] = (float)dmin(hi_p[d], r->hi[d]);
            empty |= !(piece.lo[d] <= piece.hi[d]);
        }
        if (empty)
            continue;
        box_union(&bins[k].b, &piece);
        if (first == nb)
            first = k;
        last = k;
    }
    if (first == nb) { /* the box reaches into slabs the triangle does not: keep it whole */
        box_grow(&bins[k0].b, r->lo, r->hi);
        first = last = k0;
    }
    bins[first].enter++;
    bins[last].exit++;
}

static void eval_spatial(const sbvh_ctx *c, const isect_prim_ref *refs, size_t n, const bbox *nb_box,
                         sp_split *sp)
{
    sp->axis = -1;
    sp->cost = INFINITY;
    const unsigned nb = SPATIAL_BINS;
    sbin bins[SPATIAL_BINS];
    double right[SPATIAL_BINS];
    bbox rbox[SPATIAL_BINS];
    size_t rcnt[SPATIAL_BINS];
    double longest = 0.0;
    for (int a = 0; a < 3; a++)
        longest = dmax(longest, (double)nb_box->hi[a] - (double)nb_box->lo[a]);
    for (int a = 0; a < 3; a++) {
        double lo = nb_box->lo[a], hi = nb_box->hi[a];
        if (!(hi > lo) || !isfinite(lo) || !isfinite(hi) || hi - lo < SPATIAL_MIN_EXTENT * longest)
            continue;
        double w = (hi - lo) / nb;
        if (!(w > 0.0))
            continue;
        for (unsigned i = 0; i < nb; i++) {
            box_empty(&bins[i].b);
            bins[i].enter = bins[i].exit = 0;
        }
        for (size_t i = 0; i < n; i++)
            bin_spatial(c, &refs[i], a, lo, w, bins, nb);
        bbox acc;
        box_empty(&acc);
        size_t cnt = 0;
        for (unsigned p = nb - 1; p >= 1; p--) {
            box_union(&acc, &bins[p].b);
            cnt += bins[p].exit;
            right[p] = cnt ? box_area(&acc) * (double)cnt : -1.0;
            rbox[p] = acc;
            rcnt[p] = cnt;
        }
        box_empty(&acc);
        cnt = 0;
        for (unsigned p = 1; p < nb; p++) {
            box_union(&acc, &bins[p - 1].b);
            cnt += bins[p - 1].enter;
            if (cnt == 0 || right[p] < 0.0)
                continue;
            double cost = box_area(&acc) * (double)cnt + right[p];
            if (cost < sp->cost) {
                sp->cost = cost;
                sp->axis = a;
                sp->plane = p;
                sp->lo = lo;
                sp->w = w;
                sp->lb = acc;
                sp->rb = rbox[p];
                sp->nl = cnt;
                sp->nr = rcnt[p];
            }
        }
    }
}

/* Perform spatial split sp of refs[0, n), with reference unsplitting: the
 * left references go to scratch[0, *nl), the right ones to
 * scratch[cap - *nr, cap) (*nl + *nr <= cap).  false when over the cap
 * or when a side came out empty (the caller then splits by objects). */
static bool do_spatial(sbvh_ctx *c, const isect_prim_ref *refs, size_t n, size_t cap, const sp_split *sp,
                       isect_prim_ref *scratch, size_t *nl, size_t *nr)
{
    const int a = sp->axis;
    const double s = sp->lo + (double)sp->plane * sp->w, inv = 1.0 / sp->w;
    /* the paper's unsplitting compares against the binned children */
    const isect_cut_plane cut = {a, s, sp->lb, sp->rb, box_area(&sp->lb), box_area(&sp->rb), (double)sp->nl,
                                 (double)sp->nr};
    /* left grows up from scratch[0], right down from scratch[cap - 1]; the
     * budget test below keeps il + ir <= cap */
    isect_prim_ref *l = scratch, *r = scratch + cap - 1;
    size_t il = 0, ir = 0;
    for (size_t i = 0; i < n; i++) {
        const isect_prim_ref *x = &refs[i];
        int side; /* -1 left, 1 right, 0 both */
        bbox lb, rb;
        if (!is_triangle(c, x)) {
            double ce = 0.5 * (double)clamp_half(x->lo[a]) + 0.5 * (double)clamp_half(x->hi[a]);
            side = sbin_of(ce, sp->lo, inv, SPATIAL_BINS) < sp->plane ? -1 : 1;
        } else {
            unsigned k0 = sbin_of(x->lo[a], sp->lo, inv, SPATIAL_BINS);
            unsigned k1 = sbin_of(x->hi[a], sp->lo, inv, SPATIAL_BINS);
            if (k1 < sp->plane) {
                side = -1;
            } else if (k0 >= sp->plane) {
                side = 1;
            } else {
                side = isect__cut_reference(c->s, x, &cut, &lb, &rb);
            }
        }
        if (side == 0 && il + ir + (n - i) + 1 > cap)
            side = (x->hi[a] - s) > (s - x->lo[a]) ? 1 : -1; /* no budget left here: keep it whole */
        switch (side) {
        case -1: l[il++] = *x; break;
        case 1: *(r - ir++) = *x; break;
        case -2: l[il] = *x; set_ref_box(&l[il++], &lb); break;
        case 2: *(r - ir) = *x; set_ref_box(r - ir++, &rb); break;
        default:
            l[il] = *x;
            set_ref_box(&l[il++], &lb);
            *(r - ir) = *x;
            set_ref_box(r - ir++, &rb);
            break;
        }
    }
    if (il == 0 || ir == 0 || il + ir > cap)
        return false;
    *nl = il, *nr = ir;
    return true;
}

/* Object split of refs[0, n) in place: by the binned plane o, or the median
 * on the widest centroid axis (o == NULL); returns the left count. */
static size_t do_object(isect_prim_ref *refs, size_t n, const bbox *cb, const obj_split *o)
{
    size_t mid;
    if (o) {
        size_t i = 0, j = n;
        while (i < j) {
            if (obin_of(&refs[i], o->axis, o->lo, o->scale, o->nbins) < o->plane) {
                i++;
            } else {
                j--;
                isect_prim_ref t = refs[i];
                refs[i] = refs[j];
                refs[j] = t;
            }
        }
        mid = i;
    } else {
        mid = n;
    }
    if (mid == 0 || mid == n) {
        const int axis = widest_axis(cb);
        if (axis >= 0)
            sort_refs(refs, n, axis);
        mid = n / 2;
    }
    return mid;
}

/* The subtree of refs[0, n) at node `slot` by bvh_sah.c's binned SAH. */
static void build_binned(sbvh_ctx *c, uint32_t slot, isect_prim_ref *refs, size_t n, const bbox *nb,
                         const bbox *cb, unsigned level)
{
    if (!isect__grow_array(c->alloc, (void **)&c->nodes, &c->node_cap, c->node_used, c->node_used + 2 * n - 2,
                           sizeof *c->nodes) ||
        !isect__grow_array(c->alloc, (void **)&c->out, &c->out_cap, c->out_used, c->out_used + n,
                           sizeof *c->out)) {
        c->oom = true;
        c->nodes[slot].count = 1;
        return;
    }
    isect_bvh_node root;
    c->node_used += isect__bvh_sah_subtree(refs, n, nb, cb, c->max_leaf, level, &root, c->nodes + c->node_used,
                                           c->node_used, (uint32_t)c->out_used);
    c->nodes[slot] = root;
    memcpy(c->out + c->out_used, refs, n * sizeof *refs);
    c->out_used += n;
}

/* Build the subtree of the n references at c->pool[base] at node `slot`;
 * it may hold at most cap references, in c->pool[base, base + cap). */
static void build(sbvh_ctx *c, uint32_t slot, size_t base, size_t n, size_t cap, unsigned level)
{
    /* (a subtree the binned builder is to build becomes a task too: the
     * calling thread's context keeps no leaves) */
    if (c->tasks && (n <= c->task_max || n < c->binned_below)) {
        /* the calling thread: allocating is fine */
        if (!isect__grow_array(c->alloc, (void **)&c->tasks, &c->task_cap, c->task_count, c->task_count + 1,
                               sizeof *c->tasks)) {
            c->oom = true;
            c->nodes[slot].count = 1;
            return;
        }
        sbvh_task *t = &c->tasks[c->task_count++];
        memset(t, 0, sizeof *t);
        t->slot = slot, t->base = base, t->n = n, t->cap = cap, t->level = level;
        c->nodes[slot].index = 0;
        c->nodes[slot].count = 0;
        return;
    }
    isect_prim_ref *refs = c->pool + base;
    /* the subtree's part of the scratch array: disjoint from any other
     * subtree's, so tasks may split at the same time */
    isect_prim_ref *scratch = c->scratch + base;
    bbox nb, cb;
    bounds_of(refs, 0, n, &nb, &cb);
    set_box(&c->nodes[slot], &nb);
    c->nodes[slot].index = 0;
    c->nodes[slot].count = 0;
    bool any = false;
    for (int a = 0; a < 3; a++)
        any |= cb.hi[a] > cb.lo[a];
    size_t nl = 0, nr = 0;
    bool spatial = false;
    if (n <= 1 || ((!any || level >= ISECT_BVH_SAH_LEVELS) && n <= c->max_leaf)) {
        make_leaf(c, slot, refs, n);
        return;
    }
    if (n < c->binned_below) {
        build_binned(c, slot, refs, n, &nb, &cb, level);
        return;
    }
    if (!any || level >= ISECT_BVH_SAH_LEVELS) {
        nl = do_object(refs, n, &cb, NULL);
    } else {
        obj_split o;
        eval_object(refs, n, &cb, &o);
        sp_split sp;
        sp.axis = -1;
        sp.cost = INFINITY;
        if (o.axis >= 0 && cap > n && c->root_area > 0.0 && overlap_area(&o.lb, &o.rb) / c->root_area > ALPHA)
            eval_spatial(c, refs, n, &nb, &sp);
        const double best = sp.cost < o.cost ? sp.cost : o.cost;
        const double area = box_area(&nb);
        if (n <= c->max_leaf) {
            double leaf_cost = SAH_ISECT * (double)n;
            double split_cost = area > 0.0 && isfinite(best) ? SAH_TRAV + SAH_ISECT * best / area
                                                               : SAH_TRAV + leaf_cost;
            if (leaf_cost <= split_cost) {
                make_leaf(c, slot, refs, n);
                return;
            }
        }
        if (sp.axis >= 0 && sp.cost < o.cost)
            spatial = do_spatial(c, refs, n, cap, &sp, scratch, &nl, &nr);
        if (!spatial)
            nl = do_object(refs, n, &cb, o.axis >= 0 ? &o : NULL);
    }
    if (!spatial)
        nr = n - nl;
    uint32_t pair = new_pair(c);
    if (!pair) {
        c->nodes[slot].count = 1; /* out of memory: c->oom is set, the build fails */
        return;
    }
    c->nodes[slot].index = pair;
    /* share the headroom in proportion to the children's sizes */
    size_t total = nl + nr, extra = cap - total;
    size_t cl = nl + (size_t)((double)extra * (double)nl / (double)total);
    if (cl > cap - nr)
        cl = cap - nr;
    /* the left part at base, the right part at base + cl */
    if (spatial) {
        memcpy(refs, scratch, nl * sizeof *refs);
        for (size_t j = 0; j < nr; j++)
            refs[cl + j] = scratch[cap - 1 - j];
    } else if (cl != nl) {
        memmove(refs + cl, refs + nl, nr * sizeof *refs);
    }
    build(c, pair, base, nl, cl, level + 1);
    build(c, pair + 1, base + cl, nr, cap - cl, level + 1);
}

static void task_range(void *p, size_t begin, size_t end)
{
    sbvh_task *tasks = p;
    for (size_t i = begin; i < end; i++) {
        sbvh_task *t = &tasks[i];
        build(&t->ctx, 0, t->base, t->n, t->cap, t->level);
    }
}

/* The handoff size (see the file comment); the environment variable
 * ISECT_SBVH_BINNED_BELOW, a decimal count, replaces it for tests and
 * benchmarks (0: spatial splits are evaluated at every node). */
static size_t binned_below(size_t count)
{
    size_t v;
    if (isect__env_size("ISECT_SBVH_BINNED_BELOW", &v))
        return v;
    return count / 64 < SBVH_BINNED_BELOW ? count / 64 : SBVH_BINNED_BELOW;
}

/* The first size of the top's task list (it grows when a lopsided top
 * makes more): about two tasks per task_max references. */
static size_t task_bound(size_t max_refs, size_t task_max) { return 2 * (max_refs / task_max) + 2; }

isect_status isect__bvh_build_sbvh(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                   size_t count, size_t max_refs, const isect_build_options *options,
                                   bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    sbvh_ctx c;
    memset(&c, 0, sizeof c);
    c.s = s;
    c.alloc = alloc;
    c.max_leaf = bvh->max_leaf;
    if (max_refs < count)
        max_refs = count;
    if (max_refs > ISECT_BVH_MAX_REFERENCES)
        max_refs = ISECT_BVH_MAX_REFERENCES > count ? ISECT_BVH_MAX_REFERENCES : count;
    /* subtrees of at most task_max references are built as tasks on the
     * build threads; the split depends on the tree only, so the tree is the
     * same for any thread count */
    c.task_max = count / 32 > SBVH_TASK_MIN ? count / 32 : SBVH_TASK_MIN;
    c.binned_below = binned_below(count);
    c.task_cap = task_bound(max_refs, c.task_max);
    c.tasks = isect__alloc_array(alloc, c.task_cap, sizeof *c.tasks);
    c.node_cap = 2 * c.task_cap + 2; /* the top (new_pair grows it if need be) */
    c.nodes = isect__alloc_array(alloc, c.node_cap, sizeof *c.nodes);
    c.out_cap = 1; /* the top has no leaves: its nodes hold > task_max references */
    c.out = isect__alloc_array(alloc, c.out_cap, sizeof *c.out);
    c.pool = isect__alloc_array(alloc, max_refs, sizeof *c.pool);
    c.scratch = isect__alloc_array(alloc, max_refs, sizeof *c.scratch);
    if (!c.tasks || !c.nodes || !c.out || !c.pool || !c.scratch) {
        isect__free(alloc, c.tasks);
        isect__free(alloc, c.nodes);
        isect__free(alloc, c.out);
        isect__free(alloc, c.pool);
        isect__free(alloc, c.scratch);
        isect__free(alloc, refs);
        isect__free(alloc, bvh);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }
    memcpy(c.pool, refs, count * sizeof *refs);
    isect__free(alloc, refs);
    memset(&c.nodes[1], 0, sizeof c.nodes[1]);
    c.node_used = 2;
    bbox root, cb;
    bounds_of(c.pool, 0, count, &root, &cb);
    c.root_area = box_area(&root);
    build(&c, 0, 0, count, max_refs, 1); /* the top; the rest becomes tasks */
    const unsigned threads = isect__resolve_threads(options->threads);
    /* each task's arrays, allocated here (the allocator need not be
     * thread-safe): at most cap leaves and cap - 1 interior nodes, plus its
     * root and padding slots, and cap references */
    for (size_t i = 0; !c.oom && i < c.task_count; i++) {
        sbvh_task *t = &c.tasks[i];
        t->ctx = c;
        t->ctx.tasks = NULL;
        t->ctx.node_cap = 2 * t->cap + 2;
        t->ctx.node_used = 2;
        t->ctx.nodes = isect__alloc_array(alloc, t->ctx.node_cap, sizeof *t->ctx.nodes);
        t->ctx.out_cap = t->cap;
        t->ctx.out_used = 0;
        t->ctx.out = isect__alloc_array(alloc, t->ctx.out_cap, sizeof *t->ctx.out);
        c.oom = !t->ctx.nodes || !t->ctx.out;
    }
    if (!c.oom)
        isect__parallel_for(c.task_count, 1, threads, task_range, c.tasks);
    isect__free(alloc, c.pool);
    isect__free(alloc, c.scratch);
    /* concatenate: the top nodes, then each task's nodes from its slot 2 on;
     * its references after the earlier tasks' */
    size_t nodes_total = c.node_used, refs_total = 0;
    for (size_t i = 0; i < c.task_count; i++) {
        c.oom |= c.tasks[i].ctx.oom || !c.tasks[i].ctx.nodes || !c.tasks[i].ctx.out;
        nodes_total += c.tasks[i].ctx.node_used - 2;
        refs_total += c.tasks[i].ctx.out_used;
    }
    isect_bvh_node *nodes = c.oom ? NULL : isect__alloc_array(alloc, nodes_total, sizeof *nodes);
    isect_prim_ref *out = c.oom ? NULL : isect__alloc_array(alloc, refs_total ? refs_total : 1, sizeof *out);
    isect_bvh_prim *prims = NULL;
    if (nodes && out && leaf_copies)
        prims = isect__alloc_array(alloc, refs_total ? refs_total : 1, sizeof *prims);
    const bool ok = nodes && out && (!leaf_copies || prims);
    if (ok) {
        memcpy(nodes, c.nodes, c.node_used * sizeof *nodes);
        size_t pos = c.node_used, rpos = 0;
        for (size_t i = 0; i < c.task_count; i++) {
            const sbvh_ctx *x = &c.tasks[i].ctx;
            const uint32_t shift = (uint32_t)(pos - 2), rshift = (uint32_t)rpos;
            for (size_t l = 0; l < x->node_used; l++) {
                if (l == 1)
                    continue; /* the task's padding slot */
                isect_bvh_node n = x->nodes[l];
                n.index += n.count ? rshift : shift;
                nodes[l == 0 ? c.tasks[i].slot : pos + l - 2] = n;
            }
            memcpy(out + rpos, x->out, x->out_used * sizeof *out);
            pos += x->node_used - 2;
            rpos += x->out_used;
        }
    }
    for (size_t i = 0; i < c.task_count; i++) {
        isect__free(alloc, c.tasks[i].ctx.nodes);
        isect__free(alloc, c.tasks[i].ctx.out);
    }
    isect__free(alloc, c.tasks);
    isect__free(alloc, c.nodes);
    isect__free(alloc, c.out);
    if (!ok) {
        isect__free(alloc, nodes);
        isect__free(alloc, out);
        isect__free(alloc, prims);
        isect__free(alloc, bvh);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }
    return isect__bvh_finish(s, bvh, out, refs_total, nodes, nodes_total, prims, threads);
}
