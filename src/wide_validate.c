/*
 * wide_validate.c — the 8-wide tree's validator (see wide.h).
 */
#include "wide.h"
#include "bvh.h"

#include <stdio.h>
#include <stdlib.h>

static void slot_box(const isect_node8 *n, int i, float lo[3], float hi[3])
{
    lo[0] = n->lo_x[i], lo[1] = n->lo_y[i], lo[2] = n->lo_z[i];
    hi[0] = n->hi_x[i], hi[1] = n->hi_y[i], hi[2] = n->hi_z[i];
}

/* The leaf references found so far: scene-wide primitive index and the
 * box of the leaf holding it (checked by isect__validate_references). */
typedef struct ref_list {
    uint32_t *prim;
    float (*box)[6];
    size_t n, cap;
} ref_list;

/* Check one leaf: its lanes hold the right kinds and exact corner copies,
 * and no other leaf claimed them (blocks are shared: the leaf's triangles
 * are lanes [lane, lane + ntri) from its first block on, its generic
 * primitives whole blocks after those); records its primitives with the
 * leaf box. */
static isect_status check_leaf(const isect_scene *s, const isect_wide_bvh *w, uint32_t ref, uint32_t aux,
                               const float lo[3], const float hi[3], ref_list *refs, uint8_t *claimed,
                               char *msg, size_t size)
{
    const uint32_t first = ref & ~ISECT_CHILD_LEAF, nt = aux & 0xFF, ng = (aux >> 8) & 0xFF;
    const uint32_t lane0 = ISECT_AUX_LANE(aux), ntri = ISECT_AUX_NTRI(aux);
    if ((size_t)first + nt + ng > w->block_count || nt + ng == 0)
        return isect__validate_fail(msg, size, "leaf blocks %u+%u+%u out of range", first, nt, ng);
    if (nt != (lane0 + ntri + ISECT_WIDE - 1) / ISECT_WIDE || (nt == 0 && lane0 != 0))
        return isect__validate_fail(msg, size, "leaf at block %u: %u triangles from lane %u in %u blocks", first,
                                    ntri, lane0, nt);
    for (uint32_t k = 0; k < nt + ng; k++) {
        const isect_block8 *b = &w->blocks[first + k];
        for (int l = 0; l < ISECT_WIDE; l++) {
            const uint32_t at = k * ISECT_WIDE + (uint32_t)l; /* lane index from the first block */
            if (k < nt && (at < lane0 || at >= lane0 + ntri))
                continue; /* another leaf's lane */
            uint32_t gid = b->geom_id[l], pid = b->prim_id[l];
            if (gid == ISECT_INVALID_ID) {
                if (k < nt)
                    return isect__validate_fail(msg, size, "block %u lane %d: empty lane inside a leaf's run",
                                                first + k, l);
                continue;
            }
            const size_t bit = (size_t)(first + k) * ISECT_WIDE + (size_t)l;
            if (claimed[bit / 8] & (1u << (bit % 8)))
                return isect__validate_fail(msg, size, "block %u lane %d: in two leaves", first + k, l);
            claimed[bit / 8] |= (uint8_t)(1u << (bit % 8));
            if (gid >= s->geom_count || pid >= s->geoms[gid].prim_count || !s->geoms[gid].valid[pid])
                return isect__validate_fail(msg, size, "block %u lane %d: bad primitive (%u, %u)", first + k, l, gid, pid);
            const isect_geometry *g = &s->geoms[gid];
            if ((g->kind == ISECT_GEOM_TRIANGLES) != (k < nt))
                return isect__validate_fail(msg, size, "block %u: primitive of the wrong kind", first + k);
            if (refs->n == refs->cap)
                return isect__validate_fail(msg, size, "more leaf references than the %zu the stats say",
                                            s->stats.reference_count);
            refs->prim[refs->n] = g->prim_offset + pid;
            memcpy(refs->box[refs->n], lo, 3 * sizeof(float));
            memcpy(refs->box[refs->n] + 3, hi, 3 * sizeof(float));
            refs->n++;
            if (g->kind == ISECT_GEOM_TRIANGLES) {
                const uint32_t *ix = isect__triangle(g, pid);
                for (int c = 0; c < 3; c++)
                    for (int a = 0; a < 3; a++) {
                        float x = b->v[c][a][l], y = isect__vertex(g, ix[c])[a];
                        if (memcmp(&x, &y, sizeof x) != 0)
                            return isect__validate_fail(msg, size, "block %u lane %d: corner copy differs", first + k, l);
                        /* the SIMD kernels' overflow guard relies on it */
                        if (!(fabsf(x) <= s->wide->tri_max_abs))
                            return isect__validate_fail(msg, size, "block %u lane %d: a corner beyond tri_max_abs %g",
                                                        first + k, l, (double)s->wide->tri_max_abs);
                    }
            }
        }
    }
    return ISECT_OK;
}

/* Every lane either belongs to exactly one leaf (checked in check_leaf and
 * here: none left unclaimed) or is empty: no id and NaN corners, which no
 * test accepts (the kernels test whole blocks). */
static isect_status check_lanes(const isect_wide_bvh *w, const uint8_t *claimed, char *msg, size_t size)
{
    for (size_t b = 0; b < w->block_count; b++)
        for (int l = 0; l < ISECT_WIDE; l++) {
            const size_t bit = b * ISECT_WIDE + (size_t)l;
            const bool mine = claimed[bit / 8] & (1u << (bit % 8));
            const isect_block8 *bl = &w->blocks[b];
            if (bl->geom_id[l] != ISECT_INVALID_ID) {
                if (!mine)
                    return isect__validate_fail(msg, size, "block %zu lane %d: in no leaf", b, l);
                continue;
            }
            for (int c = 0; c < 3; c++)
                for (int a = 0; a < 3; a++)
                    if (!isnan(bl->v[c][a][l]))
                        return isect__validate_fail(msg, size, "block %zu lane %d: empty lane with a corner", b, l);
        }
    return ISECT_OK;
}

isect_status isect__wide_validate(const isect_scene *s, char *msg, size_t size)
{
    const isect_wide_bvh *w = s->wide;
    if (msg && size)
        msg[0] = '\0';
    ref_list refs = {NULL, NULL, 0, s->stats.reference_count};
    refs.prim = malloc((refs.cap ? refs.cap : 1) * sizeof *refs.prim);
    refs.box = malloc((refs.cap ? refs.cap : 1) * sizeof *refs.box);
    uint8_t *claimed = calloc(w->block_count + 1, 1); /* a bit per lane: 8 lanes a block */
    if (!refs.prim || !refs.box || !claimed) {
        free(refs.prim);
        free(refs.box);
        free(claimed);
        return isect__validate_fail(msg, size, "out of memory");
    }
    isect_status st = ISECT_OK;
    if (w->root != ISECT_CHILD_EMPTY) {
        struct {
            uint32_t ref, aux;
            int depth;
            float lo[3], hi[3];
        } stack[ISECT_WIDE * (ISECT_WIDE_MAX_DEPTH + 1)];
        int sp = 0;
        stack[sp].ref = w->root, stack[sp].aux = w->root_aux, stack[sp].depth = 0;
        memcpy(stack[sp].lo, w->root_lo, sizeof w->root_lo);
        memcpy(stack[sp].hi, w->root_hi, sizeof w->root_hi);
        sp++;
        while (sp > 0 && st == ISECT_OK) {
            sp--;
            uint32_t ref = stack[sp].ref, aux = stack[sp].aux;
            int depth = stack[sp].depth;
            float lo[3], hi[3];
            memcpy(lo, stack[sp].lo, sizeof lo);
            memcpy(hi, stack[sp].hi, sizeof hi);
            if (depth > ISECT_WIDE_MAX_DEPTH) {
                st = isect__validate_fail(msg, size, "deeper than %d levels", ISECT_WIDE_MAX_DEPTH);
                break;
            }
            if (ref & ISECT_CHILD_LEAF) {
                st = check_leaf(s, w, ref, aux, lo, hi, &refs, claimed, msg, size);
                continue;
            }
            if (ref >= w->node_count) {
                st = isect__validate_fail(msg, size, "node %u out of range", ref);
                break;
            }
            const isect_node8 *n = &w->nodes[ref];
            int kids = 0;
            for (int i = 0; i < ISECT_WIDE; i++) {
                if (n->child[i] == ISECT_CHILD_EMPTY)
                    continue;
                kids++;
                float clo[3], chi[3];
                slot_box(n, i, clo, chi);
                if (!isect__box_inside(clo, chi, lo, hi)) {
                    st = isect__validate_fail(msg, size, "node %u child %d box not inside its parent's", ref, i);
                    break;
                }
                stack[sp].ref = n->child[i], stack[sp].aux = n->aux[i], stack[sp].depth = depth + 1;
                memcpy(stack[sp].lo, clo, sizeof clo);
                memcpy(stack[sp].hi, chi, sizeof chi);
                sp++;
            }
            if (st == ISECT_OK && kids < 2)
                st = isect__validate_fail(msg, size, "node %u has %d children", ref, kids);
        }
    }
    if (st == ISECT_OK)
        st = check_lanes(w, claimed, msg, size);
    free(claimed);
    /* every primitive referenced, inside (or, cut, covered by) its leaf boxes */
    if (st == ISECT_OK)
        st = isect__validate_references(s, refs.prim, (const float (*)[6])refs.box, refs.n, msg, size);
    free(refs.prim);
    free(refs.box);
    return st;
}
