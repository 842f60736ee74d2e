/*
 * obj_load.c — Wavefront OBJ exactly as ../shared/bench/PROTOCOL.md §1 reads
 * it: only `v` and `f` lines, `\r` is white space, positions correctly
 * rounded to float (mesh_parse_float), corners i, i/t, i//n, i/t/n with
 * negative relative indices, fan triangulation (c0, cj, cj+1), `#` ends a
 * line.  Positive indices may point at vertices defined later in the file,
 * so their range is checked once the whole file is read.
 *
 * The file is read through zlib (plain or gzip alike) in 4 MiB chunks and
 * parsed in place, line by line, without strtof on the common path.
 *
 * Measured (gcc 12 -O2, 2-core VM, warm cache, mesh_load on an idle
 * machine): dragon.obj.gz (871,414 tris, 33 MB of text) 0.19 s wall, about
 * what `zcat` alone takes (0.20 s): inflate dominates; the same file
 * uncompressed parses in 0.09 s of CPU.  crytek_sponza.obj.gz 0.06 s,
 * bunny.obj.gz 0.02 s.  Every vertex of dragon and sponza is bitwise equal
 * to strtof's reading.
 */
#include "mesh.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#define OBJ_CHUNK ((size_t)1 << 22)

typedef struct line_reader {
    gzFile f;
    char *buf;
    size_t cap, len, pos;
    bool eof;
    bool has_nul; /* some chunk held a NUL byte: check every line */
} line_reader;

/* a forward reference that raised the largest positive index seen so far */
typedef struct fwd_ref {
    uint64_t index; /* 1-based, as written */
    size_t line;
} fwd_ref;

typedef struct obj_state {
    const char *path;
    char *err;
    size_t err_size;
    size_t line;
    float *v;
    size_t nv, vcap;
    uint32_t *tri;
    size_t nt, tcap;
    uint32_t *poly;
    size_t pcap;
    fwd_ref *fwd;
    size_t nfwd, fcap;
    uint64_t max_index; /* largest positive index seen */
} obj_state;

static inline bool is_ws(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

/* end of a token: white space, end of line or a comment */
static inline bool is_end(char c) { return c == '\0' || c == '#' || is_ws(c); }

static bool fail(obj_state *s, const char *what)
{
    mesh_error(s->err, s->err_size, "%s:%zu: %s", s->path, s->line, what);
    return false;
}

/* 0 = line returned, 1 = end of file, -1 = error (message written) */
static int next_line(line_reader *r, obj_state *s, char **out)
{
    for (;;) {
        char *start = r->buf + r->pos;
        char *nl = memchr(start, '\n', r->len - r->pos);
        if (nl || (r->eof && r->pos < r->len)) {
            char *end = nl ? nl : r->buf + r->len;
            *end = '\0';
            r->pos = (size_t)(end - r->buf) + (nl ? 1 : 0);
            s->line++;
            if (r->has_nul && memchr(start, '\0', (size_t)(end - start))) {
                fail(s, "NUL byte in the text (binary data, not an OBJ file?)");
                return -1;
            }
            *out = start;
            return 0;
        }
        if (r->eof)
            return 1;
        /* keep the partial line, refill behind it */
        memmove(r->buf, start, r->len - r->pos);
        r->len -= r->pos;
        r->pos = 0;
        /* ramp up to OBJ_CHUNK (small files stay small); keep at least
         * half the buffer free for a long line */
        size_t target = r->cap < OBJ_CHUNK ? 2 * r->cap : r->cap;
        if (r->len > target / 2)
            target = r->len > SIZE_MAX / 2 - 1 ? SIZE_MAX : 2 * r->len + 2;
        if (target != r->cap) {
            size_t cap = r->cap;
            void *b = r->buf;
            if (!mesh_grow(&b, &cap, target, 1)) {
                s->line++;
                fail(s, "out of memory (line too long?)");
                return -1;
            }
            r->buf = b;
            r->cap = cap;
        }
        size_t want = r->cap - 1 - r->len; /* room for the final NUL */
        if (want > (size_t)1 << 30)
            want = (size_t)1 << 30;
        int n = gzread(r->f, r->buf + r->len, (unsigned)want);
        int zerr = Z_OK;
        const char *zmsg = gzerror(r->f, &zerr);
        if (n < 0 || (zerr != Z_OK && !(zerr == Z_BUF_ERROR && n > 0))) {
            mesh_error(s->err, s->err_size, "%s:%zu: read error: %s", s->path, s->line + 1,
                       zerr == Z_ERRNO ? strerror(errno) : zmsg);
            return -1;
        }
        if (n == 0)
            r->eof = true;
        else if (memchr(r->buf + r->len, '\0', (size_t)n))
            r->has_nul = true;
        r->len += (size_t)n;
    }
}

static bool parse_vertex(obj_state *s, const char *p)
{
    if (s->nv == UINT32_MAX)
        return fail(s, "too many vertices (more than 2^32-1)");
    if (s->nv == s->vcap && !mesh_grow((void **)&s->v, &s->vcap, s->nv + 1, 3 * sizeof(float)))
        return fail(s, "out of memory for vertices");
    float *out = s->v + 3 * s->nv;
    for (int k = 0; k < 3; k++) {
        while (is_ws(*p))
            p++;
        if (*p == '\0' || *p == '#')
            return fail(s, "vertex with fewer than 3 coordinates");
        const char *e = mesh_parse_float(p, &out[k]);
        if (!e || !is_end(*e))
            return fail(s, "malformed vertex coordinate");
        if (!isfinite(out[k])) {
            /* inf, nan, or a number beyond the float range (1e39 rounds to inf) */
            char what[96];
            snprintf(what, sizeof what, "non-finite vertex coordinate %.*s (infinite, NaN or beyond +-3.4e38)",
                     (int)(e - p < 32 ? e - p : 32), p);
            return fail(s, what);
        }
        p = e;
    }
    s->nv++; /* anything after the third number is ignored */
    return true;
}

/* [-]digits; *neg and *v (saturated at > 2^32) out; NULL if no digits */
static const char *parse_int(const char *p, bool *neg, uint64_t *v)
{
    *neg = false;
    if (*p == '-') {
        *neg = true;
        p++;
    }
    if (!(*p >= '0' && *p <= '9'))
        return NULL;
    uint64_t x = 0;
    while (*p >= '0' && *p <= '9') {
        if (x <= (UINT64_C(1) << 33))
            x = x * 10 + (uint64_t)(*p - '0');
        p++;
    }
    *v = x;
    return p;
}

static bool parse_face(obj_state *s, const char *p)
{
    size_t n = 0;
    char msg[160];
    for (;;) {
        while (is_ws(*p))
            p++;
        if (*p == '\0' || *p == '#')
            break;
        bool neg, tneg;
        uint64_t idx, tmp;
        const char *e = parse_int(p, &neg, &idx);
        if (!e)
            return fail(s, "malformed face corner (expected i, i/t, i//n or i/t/n)");
        if (*e == '/') {
            e++;
            if (*e == '/') {
                e = parse_int(e + 1, &tneg, &tmp); /* i//n */
            } else {
                e = parse_int(e, &tneg, &tmp); /* i/t or i/t/n */
                if (e && *e == '/')
                    e = parse_int(e + 1, &tneg, &tmp);
            }
            if (!e)
                return fail(s, "malformed face corner (expected i, i/t, i//n or i/t/n)");
        }
        if (!is_end(*e))
            return fail(s, "malformed face corner (expected i, i/t, i//n or i/t/n)");
        p = e;
        uint32_t v;
        if (idx == 0) {
            return fail(s, "vertex index 0 (OBJ indices start at 1)");
        } else if (neg) {
            if (idx > s->nv) {
                snprintf(msg, sizeof msg,
                         "relative vertex index -%llu out of range (%zu vertices so far)",
                         (unsigned long long)idx, s->nv);
                return fail(s, msg);
            }
            v = (uint32_t)(s->nv - idx);
        } else {
            if (idx > UINT32_MAX) {
                snprintf(msg, sizeof msg, "vertex index %llu out of range",
                         (unsigned long long)idx);
                return fail(s, msg);
            }
            if (idx > s->max_index) {
                s->max_index = idx;
                if (idx > s->nv) { /* forward reference: checked at the end */
                    if (!mesh_grow((void **)&s->fwd, &s->fcap, s->nfwd + 1, sizeof *s->fwd))
                        return fail(s, "out of memory");
                    s->fwd[s->nfwd].index = idx;
                    s->fwd[s->nfwd].line = s->line;
                    s->nfwd++;
                }
            }
            v = (uint32_t)(idx - 1);
        }
        if (n == s->pcap && !mesh_grow((void **)&s->poly, &s->pcap, n + 1, sizeof *s->poly))
            return fail(s, "out of memory");
        s->poly[n++] = v;
    }
    if (n < 3)
        return fail(s, "face with fewer than 3 corners");
    size_t add = n - 2;
    if (s->nt > SIZE_MAX / 3 - add ||
        (s->nt + add > s->tcap && !mesh_grow((void **)&s->tri, &s->tcap, s->nt + add, 3 * sizeof(uint32_t))))
        return fail(s, "out of memory for triangles");
    uint32_t *t = s->tri + 3 * s->nt;
    for (size_t j = 1; j + 1 < n; j++) {
        t[0] = s->poly[0];
        t[1] = s->poly[j];
        t[2] = s->poly[j + 1];
        t += 3;
    }
    s->nt += add;
    return true;
}

bool mesh_load_obj(const char *path, tool_mesh *mesh, char *err, size_t err_size)
{
    memset(mesh, 0, sizeof *mesh);
    obj_state s = {.path = path, .err = err, .err_size = err_size};
    line_reader r = {0};
    bool ok = false;
    errno = 0;
    r.f = gzopen(path, "rb");
    if (!r.f) {
        mesh_error(err, err_size, "%s: cannot open: %s", path,
                   errno ? strerror(errno) : "out of memory");
        return false;
    }
    gzbuffer(r.f, 1 << 18);
    r.cap = (size_t)1 << 16;
    r.buf = malloc(r.cap);
    if (!r.buf) {
        mesh_error(err, err_size, "%s: out of memory", path);
        goto done;
    }
    for (;;) {
        char *line;
        int st = next_line(&r, &s, &line);
        if (st < 0)
            goto done;
        if (st > 0)
            break;
        while (is_ws(*line))
            line++;
        if ((line[0] == 'v' || line[0] == 'f') && is_end(line[1])) {
            if (!(line[0] == 'v' ? parse_vertex(&s, line + 1) : parse_face(&s, line + 1)))
                goto done;
        }
    }
    if (s.line == 0) {
        s.line = 1;
        fail(&s, "empty file");
        goto done;
    }
    if (s.max_index > s.nv) {
        for (size_t i = 0; i < s.nfwd; i++) {
            if (s.fwd[i].index > s.nv) {
                char msg[160];
                snprintf(msg, sizeof msg, "vertex index %llu out of range (the file has %zu vertices)",
                         (unsigned long long)s.fwd[i].index, s.nv);
                s.line = s.fwd[i].line;
                fail(&s, msg);
                goto done;
            }
        }
    }
    mesh->vertices = s.v;
    mesh->vertex_count = s.nv;
    mesh->indices = s.tri;
    mesh->triangle_count = s.nt;
    s.v = NULL;
    s.tri = NULL;
    ok = true;
done:
    gzclose(r.f);
    free(r.buf);
    free(s.v);
    free(s.tri);
    free(s.poly);
    free(s.fwd);
    return ok;
}
