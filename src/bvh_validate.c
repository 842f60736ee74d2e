/*
 * bvh_validate.c — the binary BVH's validator (see bvh.h).
 */
#include "bvh_build.h"
#include "wide.h"

#include <stdio.h>
#include <stdlib.h>

/* Is the double point p inside box b, up to p's rounding to float? */
static bool point_in_box(const double p[3], const float *b)
{
    for (int k = 0; k < 3; k++) {
        const float down = isect__float_down(p[k]), up = isect__float_up(p[k]);
        if (!(up >= b[k] && down <= b[3 + k]))
            return false;
    }
    return true;
}

/* sample grid of the coverage check: barycentric (i/N, j/N), i + j <= N
 * (the corners, N - 1 points inside each edge, and the interior) */
#define COVER_N 16

isect_status isect__validate_references(const isect_scene *s, const uint32_t *ref_prim,
                                        const float (*ref_box)[6], size_t n, char *msg, size_t msg_size)
{
    const size_t valid = s->prim_count - s->stats.invalid_primitive_count;
    if (n != s->stats.reference_count)
        return isect__validate_fail(msg, msg_size, "%zu leaf references, the stats say %zu", n,
                                    s->stats.reference_count);
    if (n < valid)
        return isect__validate_fail(msg, msg_size, "%zu leaf references for %zu valid primitives", n, valid);
    const bool exact = n == valid; /* no spatial splits: each primitive exactly once */
    size_t *start = calloc(s->prim_count + 1, sizeof *start);
    size_t *order = malloc((n ? n : 1) * sizeof *order);
    isect_status st = ISECT_OK;
    if (!start || !order) {
        st = isect__validate_fail(msg, msg_size, "out of memory");
        goto done;
    }
    for (size_t i = 0; i < n; i++) {
        if (ref_prim[i] >= s->prim_count) {
            st = isect__validate_fail(msg, msg_size, "reference %zu: primitive %u out of range", i, ref_prim[i]);
            goto done;
        }
        start[ref_prim[i] + 1]++;
    }
    for (size_t i = 0; i < s->prim_count; i++)
        start[i + 1] += start[i];
    {
        size_t *fill = malloc((s->prim_count ? s->prim_count : 1) * sizeof *fill);
        if (!fill) {
            st = isect__validate_fail(msg, msg_size, "out of memory");
            goto done;
        }
        memcpy(fill, start, s->prim_count * sizeof *fill);
        for (size_t i = 0; i < n; i++)
            order[fill[ref_prim[i]]++] = i;
        free(fill);
    }
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        for (uint32_t p = 0; p < g->prim_count; p++) {
            const size_t x = (size_t)g->prim_offset + p, k0 = start[x], k1 = start[x + 1];
            if (!g->valid[p]) {
                if (k1 > k0) {
                    st = isect__validate_fail(msg, msg_size, "invalid geom %u prim %u in the tree", gi, p);
                    goto done;
                }
                continue;
            }
            if (k1 == k0) {
                st = isect__validate_fail(msg, msg_size, "valid geom %u prim %u not in the tree", gi, p);
                goto done;
            }
            if (exact && k1 - k0 > 1) {
                st = isect__validate_fail(msg, msg_size, "geom %u prim %u referenced twice", gi, p);
                goto done;
            }
            if (k1 - k0 == 1 || g->kind != ISECT_GEOM_TRIANGLES) {
                /* a whole reference: the primitive's bounds inside each leaf box */
                float lo[3], hi[3];
                if (!isect__prim_bounds(g, p, lo, hi)) {
                    st = isect__validate_fail(msg, msg_size, "geom %u prim %u has no bounds", gi, p);
                    goto done;
                }
                for (size_t k = k0; k < k1; k++) {
                    const float *b = ref_box[order[k]];
                    if (!isect__box_inside(lo, hi, b, b + 3)) {
                        st = isect__validate_fail(msg, msg_size, "geom %u prim %u outside its leaf box", gi, p);
                        goto done;
                    }
                }
                continue;
            }
            /* a triangle cut by spatial splits: its references' leaf boxes
             * must cover it */
            const uint32_t *ix = isect__triangle(g, p);
            double v[3][3];
            for (int c = 0; c < 3; c++)
                for (int a = 0; a < 3; a++)
                    v[c][a] = isect__vertex(g, ix[c])[a];
            for (int i = 0; i <= COVER_N; i++)
                for (int j = 0; i + j <= COVER_N; j++) {
                    double u = (double)i / COVER_N, w = (double)j / COVER_N, pt[3];
                    for (int a = 0; a < 3; a++)
                        pt[a] = v[0][a] + u * (v[1][a] - v[0][a]) + w * (v[2][a] - v[0][a]);
                    if (i == COVER_N)
                        memcpy(pt, v[1], sizeof pt);
                    if (j == COVER_N)
                        memcpy(pt, v[2], sizeof pt);
                    bool in = false;
                    for (size_t k = k0; k < k1 && !in; k++)
                        in = point_in_box(pt, ref_box[order[k]]);
                    if (!in) {
                        st = isect__validate_fail(msg, msg_size,
                                                  "geom %u prim %u: point (%d/%d, %d/%d) of the triangle in none of "
                                                  "its %zu leaf boxes",
                                                  gi, p, i, COVER_N, j, COVER_N, k1 - k0);
                        goto done;
                    }
                }
        }
    }
done:
    free(start);
    free(order);
    return st;
}

isect_status isect__bvh_validate(const isect_scene *s, char *msg, size_t msg_size)
{
    if (msg && msg_size)
        msg[0] = '\0';
    if (s && s->committed && s->options.accel == ISECT_ACCEL_BVH && !s->bvh && s->wide)
        return isect__wide_validate(s, msg, msg_size); /* the binary tree was collapsed and freed */
    if (!s || !s->committed || s->options.accel != ISECT_ACCEL_BVH || !s->bvh)
        return isect__validate_fail(msg, msg_size, "not a committed BVH scene");
    const struct isect_bvh *bvh = s->bvh;
    const size_t valid_expected = s->prim_count - s->stats.invalid_primitive_count;
    if (bvh->prim_count < valid_expected || bvh->prim_count != s->stats.reference_count)
        return isect__validate_fail(msg, msg_size, "%zu leaf primitives for %zu valid primitives (%zu references)",
                                    bvh->prim_count, valid_expected, s->stats.reference_count);
    if (bvh->prim_count == 0)
        return bvh->node_count == 0 ? ISECT_OK : isect__validate_fail(msg, msg_size, "nodes in an empty tree");
    if (bvh->node_count < 2 || bvh->node_count % 2)
        return isect__validate_fail(msg, msg_size, "node count %zu (must be even, >= 2)", bvh->node_count);
    if (bvh->max_leaf < 1 || bvh->max_leaf > ISECT_BVH_MAX_LEAF)
        return isect__validate_fail(msg, msg_size, "leaf bound %u", bvh->max_leaf);

    uint32_t *ref_prim = malloc(bvh->prim_count * sizeof *ref_prim);
    float (*ref_box)[6] = malloc(bvh->prim_count * sizeof *ref_box);
    uint8_t *covered = calloc(bvh->prim_count, 1);
    uint8_t *visited = calloc(bvh->node_count, 1);
    isect_status st = ISECT_OK;
    if (!ref_prim || !ref_box || !covered || !visited) {
        st = isect__validate_fail(msg, msg_size, "out of memory");
        goto done;
    }
    /* leaf primitive records */
    for (size_t i = 0; i < bvh->prim_count; i++) {
        const isect_bvh_prim *p = &bvh->prims[i];
        if (p->geom_id >= s->geom_count) {
            st = isect__validate_fail(msg, msg_size, "prim %zu: geom_id %u out of range", i, p->geom_id);
            goto done;
        }
        const isect_geometry *g = &s->geoms[p->geom_id];
        if (p->prim_id >= g->prim_count || !g->valid[p->prim_id] || p->kind != (uint32_t)g->kind) {
            st = isect__validate_fail(msg, msg_size, "prim %zu: bad record (geom %u prim %u kind %u)", i, p->geom_id,
                       p->prim_id, p->kind);
            goto done;
        }
        ref_prim[i] = g->prim_offset + p->prim_id;
        if (g->kind == ISECT_GEOM_TRIANGLES) {
            const uint32_t *ix = isect__triangle(g, p->prim_id);
            for (int k = 0; k < 3; k++)
                if (memcmp(&p->v[3 * k], isect__vertex(g, ix[k]), 3 * sizeof(float)) != 0) {
                    st = isect__validate_fail(msg, msg_size, "prim %zu: vertex copy differs", i);
                    goto done;
                }
        } else if (g->kind == ISECT_GEOM_SPHERES) {
            if (memcmp(p->v, isect__sphere(g, p->prim_id), 4 * sizeof(float)) != 0) {
                st = isect__validate_fail(msg, msg_size, "prim %zu: sphere copy differs", i);
                goto done;
            }
        }
    }

    /* the tree: depth-first with an explicit stack */
    struct {
        uint32_t node;
        unsigned level;
    } stack[2 * ISECT_BVH_MAX_DEPTH + 2];
    int sp = 0;
    stack[sp].node = 0;
    stack[sp++].level = 1;
    size_t leaves = 0, nodes_seen = 0;
    unsigned max_level = 0;
    while (sp > 0) {
        sp--;
        uint32_t ni = stack[sp].node;
        unsigned level = stack[sp].level;
        if (ni >= bvh->node_count || ni == 1) {
            st = isect__validate_fail(msg, msg_size, "node index %u out of range", ni);
            goto done;
        }
        if (visited[ni]++) {
            st = isect__validate_fail(msg, msg_size, "node %u reached twice", ni);
            goto done;
        }
        nodes_seen++;
        if (level > ISECT_BVH_MAX_DEPTH) {
            st = isect__validate_fail(msg, msg_size, "node %u at level %u (limit %d)", ni, level, ISECT_BVH_MAX_DEPTH);
            goto done;
        }
        if (level > max_level)
            max_level = level;
        const isect_bvh_node *n = &bvh->nodes[ni];
        for (int k = 0; k < 3; k++)
            if (!(n->lo[k] <= n->hi[k])) {
                st = isect__validate_fail(msg, msg_size, "node %u: empty or NaN box", ni);
                goto done;
            }
        if (n->count) {
            leaves++;
            if (n->count > bvh->max_leaf) {
                st = isect__validate_fail(msg, msg_size, "leaf %u holds %u primitives (bound %u)", ni, n->count,
                           bvh->max_leaf);
                goto done;
            }
            if ((size_t)n->index + n->count > bvh->prim_count) {
                st = isect__validate_fail(msg, msg_size, "leaf %u: primitives out of range", ni);
                goto done;
            }
            for (uint32_t i = n->index; i < n->index + n->count; i++) {
                if (covered[i]++) {
                    st = isect__validate_fail(msg, msg_size, "leaf primitive %u in two leaves", i);
                    goto done;
                }
                memcpy(ref_box[i], n->lo, sizeof n->lo);
                memcpy(ref_box[i] + 3, n->hi, sizeof n->hi);
            }
        } else {
            if (n->index % 2 || n->index < 2 || (size_t)n->index + 1 >= bvh->node_count) {
                st = isect__validate_fail(msg, msg_size, "node %u: bad child index %u", ni, n->index);
                goto done;
            }
            for (int c = 0; c < 2; c++) {
                const isect_bvh_node *ch = &bvh->nodes[n->index + c];
                if (!isect__box_inside(ch->lo, ch->hi, n->lo, n->hi)) {
                    st = isect__validate_fail(msg, msg_size, "node %u: child %u outside its box", ni, n->index + c);
                    goto done;
                }
                stack[sp].node = n->index + (uint32_t)c;
                stack[sp++].level = level + 1;
            }
        }
    }
    if (nodes_seen != bvh->node_count - 1) {
        st = isect__validate_fail(msg, msg_size, "%zu nodes reachable of %zu", nodes_seen, bvh->node_count - 1);
        goto done;
    }
    for (size_t i = 0; i < bvh->prim_count; i++)
        if (!covered[i]) {
            st = isect__validate_fail(msg, msg_size, "leaf primitive %zu in no leaf", i);
            goto done;
        }
    if (leaves != s->stats.leaf_count || nodes_seen != s->stats.node_count ||
        max_level != s->stats.max_depth) {
        st = isect__validate_fail(msg, msg_size, "stats disagree: leaves %zu/%zu nodes %zu/%zu depth %u/%zu", leaves,
                   s->stats.leaf_count, nodes_seen, s->stats.node_count, max_level, s->stats.max_depth);
        goto done;
    }
    /* every primitive referenced, inside (or, cut, covered by) its leaf boxes */
    st = isect__validate_references(s, ref_prim, (const float (*)[6])ref_box, bvh->prim_count, msg, msg_size);
done:
    free(ref_prim);
    free(ref_box);
    free(covered);
    free(visited);
    return st;
}

