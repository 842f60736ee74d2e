/*
 * bvh_validate.c — the binary BVH's validator (see bvh.h).
 */
#include "bvh_build.h"
#include "wide.h"

#include <stdio.h>
#include <stdlib.h>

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
    if (bvh->prim_count != valid_expected)
        return isect__validate_fail(msg, msg_size, "%zu leaf primitives for %zu valid primitives", bvh->prim_count,
                     valid_expected);
    if (bvh->prim_count == 0)
        return bvh->node_count == 0 ? ISECT_OK : isect__validate_fail(msg, msg_size, "nodes in an empty tree");
    if (bvh->node_count < 2 || bvh->node_count % 2)
        return isect__validate_fail(msg, msg_size, "node count %zu (must be even, >= 2)", bvh->node_count);
    if (bvh->max_leaf < 1 || bvh->max_leaf > ISECT_BVH_MAX_LEAF)
        return isect__validate_fail(msg, msg_size, "leaf bound %u", bvh->max_leaf);

    uint8_t *seen = calloc(s->prim_count ? s->prim_count : 1, 1);
    uint8_t *covered = calloc(bvh->prim_count, 1);
    uint8_t *visited = calloc(bvh->node_count, 1);
    isect_status st = ISECT_OK;
    if (!seen || !covered || !visited) {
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
        size_t gi = (size_t)g->prim_offset + p->prim_id;
        if (seen[gi]++) {
            st = isect__validate_fail(msg, msg_size, "geom %u prim %u referenced twice", p->geom_id, p->prim_id);
            goto done;
        }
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
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        for (uint32_t p = 0; p < g->prim_count; p++)
            if (g->valid[p] && !seen[(size_t)g->prim_offset + p]) {
                st = isect__validate_fail(msg, msg_size, "valid geom %u prim %u not in the tree", gi, p);
                goto done;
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
                const isect_bvh_prim *p = &bvh->prims[i];
                float lo[3], hi[3];
                if (!isect__prim_bounds(&s->geoms[p->geom_id], p->prim_id, lo, hi) ||
                    !isect__box_inside(lo, hi, n->lo, n->hi)) {
                    st = isect__validate_fail(msg, msg_size, "leaf %u: geom %u prim %u outside the leaf box", ni,
                               p->geom_id, p->prim_id);
                    goto done;
                }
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
done:
    free(seen);
    free(covered);
    free(visited);
    return st;
}

