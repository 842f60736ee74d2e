/*
 * ply_load.c — PLY 1.0 meshes: ascii, binary_little_endian and
 * binary_big_endian, optionally gzip-compressed (read through zlib).
 *
 * Used: element "vertex" with scalar properties x, y, z (any numeric type,
 * stored as float: doubles are rounded, ascii text is parsed straight to a
 * correctly rounded float) and element "face" with a list property
 * "vertex_indices" (or "vertex_index") of integer count and index types.
 * Every other property (scalar or list, any type) and every other element
 * is read and skipped.  Polygons are fan-triangulated like OBJ faces:
 * (c0, cj, cj+1).  Faces with fewer than 3 corners, indices out of range and
 * non-finite positions are errors.
 *
 * The whole (decompressed) file is read into memory first, so the counts
 * claimed by the header are checked against the bytes that really follow
 * (count x minimum record size) before anything is allocated for them.
 * Errors name the file and the line (header, ascii data) or the byte offset
 * in the decompressed stream (binary data).
 */
#include "mesh.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

enum ply_type { PT_INT8, PT_UINT8, PT_INT16, PT_UINT16, PT_INT32, PT_UINT32, PT_FLOAT32, PT_FLOAT64 };

static const struct {
    const char *name, *alias;
    unsigned size;
} ply_types[] = {
    {"char", "int8", 1},   {"uchar", "uint8", 1},   {"short", "int16", 2},   {"ushort", "uint16", 2},
    {"int", "int32", 4},   {"uint", "uint32", 4},   {"float", "float32", 4}, {"double", "float64", 8},
};

static const int64_t ply_int_min[] = {-128, 0, -32768, 0, INT32_MIN, 0};
static const int64_t ply_int_max[] = {127, 255, 32767, 65535, INT32_MAX, UINT32_MAX};

static bool is_int_type(int t) { return t <= PT_UINT32; }

typedef struct ply_prop {
    const char *name;
    int type;       /* scalar type, or the item type of a list */
    int count_type; /* -1 for a scalar */
} ply_prop;

typedef struct ply_elem {
    const char *name;
    uint64_t count;
    size_t line; /* header line of the element */
    ply_prop *props;
    size_t nprops, pcap;
} ply_elem;

enum ply_format { PF_NONE, PF_ASCII, PF_BLE, PF_BBE };

typedef struct ply_state {
    const char *path;
    char *err;
    size_t err_size;
    char *buf; /* the whole file, NUL-terminated */
    size_t len;
    size_t pos;  /* cursor in buf */
    size_t line; /* current line (header, ascii) */
    int format;
    ply_elem *elems;
    size_t nelems, ecap;
    /* what the current record belongs to, for messages */
    const char *elem_name;
    uint64_t record;
} ply_state;

/* ------------------------------------------------------------ reading */

static bool read_all(ply_state *s)
{
    errno = 0;
    gzFile f = gzopen(s->path, "rb");
    if (!f) {
        mesh_error(s->err, s->err_size, "%s: cannot open: %s", s->path,
                   errno ? strerror(errno) : "out of memory");
        return false;
    }
    gzbuffer(f, 1 << 18);
    size_t cap = 0;
    s->buf = NULL;
    s->len = 0;
    for (;;) {
        if (!mesh_grow((void **)&s->buf, &cap, s->len + ((size_t)1 << 16) + 1, 1)) {
            mesh_error(s->err, s->err_size, "%s: out of memory reading the file", s->path);
            gzclose(f);
            return false;
        }
        size_t want = cap - 1 - s->len;
        if (want > (size_t)1 << 30)
            want = (size_t)1 << 30;
        int n = gzread(f, s->buf + s->len, (unsigned)want);
        int zerr = Z_OK;
        const char *zmsg = gzerror(f, &zerr);
        if (n < 0 || (zerr != Z_OK && !(zerr == Z_BUF_ERROR && n > 0))) {
            mesh_error(s->err, s->err_size, "%s: byte offset %zu: read error: %s", s->path,
                       s->len + (n > 0 ? (size_t)n : 0), zerr == Z_ERRNO ? strerror(errno) : zmsg);
            gzclose(f);
            return false;
        }
        if (n == 0)
            break;
        s->len += (size_t)n;
    }
    gzclose(f);
    s->buf[s->len] = '\0';
    return true;
}

static bool fail_line(ply_state *s, size_t line, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static bool fail_line(ply_state *s, size_t line, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    mesh_error(s->err, s->err_size, "%s:%zu: %s", s->path, line, msg);
    return false;
}

static bool fail_offset(ply_state *s, size_t offset, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static bool fail_offset(ply_state *s, size_t offset, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    mesh_error(s->err, s->err_size, "%s: byte offset %zu: %s", s->path, offset, msg);
    return false;
}

/* ------------------------------------------------------------- header */

static inline bool is_ws(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

/* split the header line at *p (NUL-terminated in place) into tokens */
static size_t split(char *p, char **tok, size_t max)
{
    size_t n = 0;
    for (;;) {
        while (*p && is_ws(*p))
            p++;
        if (!*p)
            return n;
        if (n == max)
            return max + 1;
        tok[n++] = p;
        while (*p && !is_ws(*p))
            p++;
        if (*p)
            *p++ = '\0';
    }
}

static int parse_type(const char *name)
{
    for (int i = 0; i < (int)(sizeof ply_types / sizeof ply_types[0]); i++)
        if (strcmp(name, ply_types[i].name) == 0 || strcmp(name, ply_types[i].alias) == 0)
            return i;
    return -1;
}

static bool parse_count(const char *t, uint64_t *out)
{
    if (!*t)
        return false;
    uint64_t v = 0;
    for (; *t; t++) {
        if (*t < '0' || *t > '9')
            return false;
        if (v > (UINT64_MAX - (uint64_t)(*t - '0')) / 10)
            return false;
        v = v * 10 + (uint64_t)(*t - '0');
    }
    *out = v;
    return true;
}

static bool parse_header(ply_state *s)
{
    s->line = 0;
    s->pos = 0;
    for (;;) {
        if (s->pos >= s->len)
            return fail_line(s, s->line + 1, "truncated header (no end_header line)");
        char *start = s->buf + s->pos;
        char *nl = memchr(start, '\n', s->len - s->pos);
        char *end = nl ? nl : s->buf + s->len;
        s->line++;
        if (memchr(start, '\0', (size_t)(end - start)))
            return fail_line(s, s->line, "NUL byte in the header (binary garbage?)");
        *end = '\0';
        s->pos = (size_t)(end - s->buf) + (nl ? 1 : 0);
        if (s->line == 1) {
            if (strcmp(start, "ply") != 0 && strcmp(start, "ply\r") != 0)
                return fail_line(s, 1, "not a PLY file (no \"ply\" magic)");
            continue;
        }
        char *tok[8];
        size_t n = split(start, tok, 7);
        if (n == 0)
            continue; /* tolerate blank lines */
        if (strcmp(tok[0], "comment") == 0 || strcmp(tok[0], "obj_info") == 0)
            continue;
        if (strcmp(tok[0], "end_header") == 0) {
            if (n != 1)
                return fail_line(s, s->line, "malformed end_header line");
            if (!nl)
                return fail_line(s, s->line, "truncated file: nothing after end_header");
            if (s->format == PF_NONE)
                return fail_line(s, s->line, "no format line in the header");
            return true;
        }
        if (strcmp(tok[0], "format") == 0) {
            if (n != 3)
                return fail_line(s, s->line, "malformed format line");
            if (s->format != PF_NONE)
                return fail_line(s, s->line, "second format line");
            if (strcmp(tok[1], "ascii") == 0)
                s->format = PF_ASCII;
            else if (strcmp(tok[1], "binary_little_endian") == 0)
                s->format = PF_BLE;
            else if (strcmp(tok[1], "binary_big_endian") == 0)
                s->format = PF_BBE;
            else
                return fail_line(s, s->line, "unknown PLY format '%.40s'", tok[1]);
            if (strcmp(tok[2], "1.0") != 0 && strcmp(tok[2], "1") != 0)
                return fail_line(s, s->line, "unsupported PLY version '%.40s'", tok[2]);
            continue;
        }
        if (strcmp(tok[0], "element") == 0) {
            uint64_t count;
            if (n != 3)
                return fail_line(s, s->line, "malformed element line");
            if (!parse_count(tok[2], &count))
                return fail_line(s, s->line, "bad element count '%.40s'", tok[2]);
            for (size_t i = 0; i < s->nelems; i++)
                if (strcmp(s->elems[i].name, tok[1]) == 0)
                    return fail_line(s, s->line, "duplicate element '%.40s'", tok[1]);
            if (!mesh_grow((void **)&s->elems, &s->ecap, s->nelems + 1, sizeof *s->elems))
                return fail_line(s, s->line, "out of memory");
            ply_elem *e = &s->elems[s->nelems++];
            memset(e, 0, sizeof *e);
            e->name = tok[1];
            e->count = count;
            e->line = s->line;
            continue;
        }
        if (strcmp(tok[0], "property") == 0) {
            if (s->nelems == 0)
                return fail_line(s, s->line, "property before any element");
            ply_elem *e = &s->elems[s->nelems - 1];
            ply_prop p;
            if (n >= 2 && strcmp(tok[1], "list") == 0) {
                if (n != 5)
                    return fail_line(s, s->line, "malformed list property line");
                p.count_type = parse_type(tok[2]);
                p.type = parse_type(tok[3]);
                p.name = tok[4];
                if (p.count_type < 0 || p.type < 0)
                    return fail_line(s, s->line, "unknown property type '%.40s'",
                                     p.count_type < 0 ? tok[2] : tok[3]);
                if (!is_int_type(p.count_type))
                    return fail_line(s, s->line, "list count type '%.40s' is not an integer type",
                                     tok[2]);
            } else {
                if (n != 3)
                    return fail_line(s, s->line, "malformed property line");
                p.count_type = -1;
                p.type = parse_type(tok[1]);
                p.name = tok[2];
                if (p.type < 0)
                    return fail_line(s, s->line, "unknown property type '%.40s'", tok[1]);
            }
            for (size_t i = 0; i < e->nprops; i++)
                if (strcmp(e->props[i].name, p.name) == 0)
                    return fail_line(s, s->line, "duplicate property '%.40s'", p.name);
            if (!mesh_grow((void **)&e->props, &e->pcap, e->nprops + 1, sizeof *e->props))
                return fail_line(s, s->line, "out of memory");
            e->props[e->nprops++] = p;
            continue;
        }
        return fail_line(s, s->line, "unknown header keyword '%.40s'", tok[0]);
    }
}

/* --------------------------------------------------------- data fields */

/* binary */

static uint64_t load_bits(const ply_state *s, const unsigned char *p, unsigned size)
{
    uint64_t v = 0;
    if (s->format == PF_BLE)
        for (unsigned i = size; i-- > 0;)
            v = (v << 8) | p[i];
    else
        for (unsigned i = 0; i < size; i++)
            v = (v << 8) | p[i];
    return v;
}

static bool bin_need(ply_state *s, size_t bytes)
{
    if (s->len - s->pos < bytes)
        return fail_offset(s, s->pos, "unexpected end of file in element '%.40s' (record %llu)",
                           s->elem_name, (unsigned long long)s->record);
    return true;
}

static bool bin_int(ply_state *s, int type, int64_t *out)
{
    unsigned size = ply_types[type].size;
    if (!bin_need(s, size))
        return false;
    uint64_t b = load_bits(s, (const unsigned char *)s->buf + s->pos, size);
    s->pos += size;
    switch (type) {
    case PT_INT8: *out = (int8_t)(uint8_t)b; break;
    case PT_INT16: *out = (int16_t)(uint16_t)b; break;
    case PT_INT32: *out = (int32_t)(uint32_t)b; break;
    default: *out = (int64_t)b; break;
    }
    return true;
}

static bool bin_real(ply_state *s, int type, float *out)
{
    if (is_int_type(type)) {
        int64_t v;
        if (!bin_int(s, type, &v))
            return false;
        *out = (float)v;
        return true;
    }
    unsigned size = ply_types[type].size;
    if (!bin_need(s, size))
        return false;
    uint64_t b = load_bits(s, (const unsigned char *)s->buf + s->pos, size);
    s->pos += size;
    if (type == PT_FLOAT32) {
        uint32_t b32 = (uint32_t)b;
        memcpy(out, &b32, 4);
    } else {
        double d;
        memcpy(&d, &b, 8);
        *out = (float)d;
    }
    return true;
}

/* ascii */

/* the next token: start in *tok, NUL-or-space terminated; false at EOF */
static bool ascii_token(ply_state *s, const char **tok)
{
    const char *p = s->buf + s->pos, *end = s->buf + s->len;
    while (p < end && is_ws(*p)) {
        if (*p == '\n')
            s->line++;
        p++;
    }
    if (p >= end) /* name the last line, not the empty one after its newline */
        return fail_line(s, s->line - (s->len > 0 && s->buf[s->len - 1] == '\n' ? 1 : 0),
                         "unexpected end of file in element '%.40s' (record %llu)", s->elem_name,
                         (unsigned long long)s->record);
    *tok = p;
    while (p < end && !is_ws(*p) && *p != '\0')
        p++;
    if (p < end && *p == '\0')
        return fail_line(s, s->line, "NUL byte in ascii data (binary garbage?)");
    s->pos = (size_t)(p - s->buf);
    return true;
}

static bool ascii_int(ply_state *s, int type, int64_t *out)
{
    const char *t;
    if (!ascii_token(s, &t))
        return false;
    const char *p = t, *end = s->buf + s->pos;
    bool neg = false;
    if (*p == '-' || *p == '+')
        neg = *p++ == '-';
    int64_t v = 0;
    if (p == end)
        goto bad;
    for (; p < end; p++) {
        if (*p < '0' || *p > '9')
            goto bad;
        if (v > ((int64_t)1 << 40))
            goto range;
        v = v * 10 + (*p - '0');
    }
    if (neg)
        v = -v;
    if (v < ply_int_min[type] || v > ply_int_max[type])
        goto range;
    *out = v;
    return true;
bad:
    return fail_line(s, s->line, "malformed %s value '%.*s' in element '%.40s'", ply_types[type].name,
                     (int)(end - t < 40 ? end - t : 40), t, s->elem_name);
range:
    return fail_line(s, s->line, "value '%.*s' out of range for %s in element '%.40s'",
                     (int)(end - t < 40 ? end - t : 40), t, ply_types[type].name, s->elem_name);
}

static bool ascii_real(ply_state *s, int type, float *out)
{
    if (is_int_type(type)) {
        int64_t v;
        if (!ascii_int(s, type, &v))
            return false;
        *out = (float)v;
        return true;
    }
    const char *t;
    if (!ascii_token(s, &t))
        return false;
    const char *end = s->buf + s->pos;
    const char *e = mesh_parse_float(t, out);
    if (e != end)
        return fail_line(s, s->line, "malformed %s value '%.*s' in element '%.40s'",
                         ply_types[type].name, (int)(end - t < 40 ? end - t : 40), t, s->elem_name);
    return true;
}

static bool read_int(ply_state *s, int type, int64_t *out)
{
    return s->format == PF_ASCII ? ascii_int(s, type, out) : bin_int(s, type, out);
}

static bool read_real(ply_state *s, int type, float *out)
{
    return s->format == PF_ASCII ? ascii_real(s, type, out) : bin_real(s, type, out);
}

/* read and drop one value of `type` */
static bool skip_value(ply_state *s, int type)
{
    if (s->format != PF_ASCII) {
        if (!bin_need(s, ply_types[type].size))
            return false;
        s->pos += ply_types[type].size;
        return true;
    }
    if (is_int_type(type)) {
        int64_t v;
        return ascii_int(s, type, &v);
    }
    float f;
    return ascii_real(s, type, &f);
}

/* the position of the current field for messages */
static bool fail_here(ply_state *s, size_t offset, const char *msg)
{
    if (s->format == PF_ASCII)
        return fail_line(s, s->line, "%s", msg);
    return fail_offset(s, offset, "%s", msg);
}

static bool read_list_count(ply_state *s, const ply_prop *p, int64_t *count, size_t *at)
{
    *at = s->pos;
    if (!read_int(s, p->count_type, count))
        return false;
    if (*count < 0) {
        char msg[160];
        snprintf(msg, sizeof msg, "negative list count %lld in element '%.40s' (record %llu)",
                 (long long)*count, s->elem_name, (unsigned long long)s->record);
        return fail_here(s, *at, msg);
    }
    return true;
}

static bool skip_prop(ply_state *s, const ply_prop *p)
{
    if (p->count_type < 0)
        return skip_value(s, p->type);
    int64_t count;
    size_t at;
    if (!read_list_count(s, p, &count, &at))
        return false;
    if (s->format != PF_ASCII) {
        uint64_t bytes = (uint64_t)count * ply_types[p->type].size;
        if (bytes > s->len - s->pos)
            return bin_need(s, (size_t)-1);
        s->pos += (size_t)bytes;
        return true;
    }
    for (int64_t i = 0; i < count; i++)
        if (!skip_value(s, p->type))
            return false;
    return true;
}

/* ----------------------------------------------------------- elements */

/* minimum bytes of one record (binary) or lower bound on characters (ascii:
 * each value is at least one character plus a separator). */
static uint64_t min_record(const ply_state *s, const ply_elem *e, int face_list)
{
    uint64_t n = 0;
    for (size_t i = 0; i < e->nprops; i++) {
        const ply_prop *p = &e->props[i];
        unsigned items = (int)i == face_list ? 3 : 0; /* a face has at least 3 corners */
        if (s->format == PF_ASCII)
            n += 2 * (1 + (uint64_t)(p->count_type >= 0 ? items : 0));
        else if (p->count_type < 0)
            n += ply_types[p->type].size;
        else
            n += ply_types[p->count_type].size + (uint64_t)items * ply_types[p->type].size;
    }
    return n;
}

static int find_prop(const ply_elem *e, const char *name)
{
    for (size_t i = 0; i < e->nprops; i++)
        if (strcmp(e->props[i].name, name) == 0)
            return (int)i;
    return -1;
}

typedef struct ply_out {
    float *v;
    size_t nv;
    uint32_t *tri;
    size_t nt, tcap;
    uint32_t *poly;
    size_t pcap;
} ply_out;

static bool read_vertices(ply_state *s, const ply_elem *e, const int xyz[3], ply_out *o)
{
    for (uint64_t r = 0; r < e->count; r++) {
        s->record = r;
        float *out = o->v + 3 * r;
        for (size_t i = 0; i < e->nprops; i++) {
            const ply_prop *p = &e->props[i];
            int k = (int)i == xyz[0] ? 0 : (int)i == xyz[1] ? 1 : (int)i == xyz[2] ? 2 : -1;
            if (k < 0) {
                if (!skip_prop(s, p))
                    return false;
                continue;
            }
            size_t at = s->pos;
            if (!read_real(s, p->type, &out[k]))
                return false;
            if (!isfinite(out[k])) {
                char msg[160];
                snprintf(msg, sizeof msg,
                         "non-finite vertex coordinate %s of vertex %llu (infinite, NaN or beyond +-3.4e38)", p->name,
                         (unsigned long long)r);
                return fail_here(s, at, msg);
            }
        }
    }
    return true;
}

static bool read_faces(ply_state *s, const ply_elem *e, int list, ply_out *o)
{
    char msg[200];
    for (uint64_t r = 0; r < e->count; r++) {
        s->record = r;
        for (size_t i = 0; i < e->nprops; i++) {
            const ply_prop *p = &e->props[i];
            if ((int)i != list) {
                if (!skip_prop(s, p))
                    return false;
                continue;
            }
            int64_t count;
            size_t at;
            if (!read_list_count(s, p, &count, &at))
                return false;
            if (count < 3) {
                snprintf(msg, sizeof msg, "face %llu has %lld corners (at least 3 needed)",
                         (unsigned long long)r, (long long)count);
                return fail_here(s, at, msg);
            }
            if (s->format != PF_ASCII &&
                (uint64_t)count * ply_types[p->type].size > s->len - s->pos)
                return bin_need(s, (size_t)-1);
            if (s->format == PF_ASCII && (uint64_t)count > (s->len - s->pos + 1) / 2) {
                snprintf(msg, sizeof msg, "face %llu claims %lld corners, more than the rest of "
                         "the file holds", (unsigned long long)r, (long long)count);
                return fail_here(s, at, msg);
            }
            if ((uint64_t)count > SIZE_MAX / 4 ||
                !mesh_grow((void **)&o->poly, &o->pcap, (size_t)count, sizeof *o->poly))
                return fail_here(s, at, "out of memory for a face");
            for (int64_t j = 0; j < count; j++) {
                int64_t idx;
                at = s->pos;
                if (!read_int(s, p->type, &idx))
                    return false;
                if (idx < 0 || (uint64_t)idx >= o->nv) {
                    snprintf(msg, sizeof msg,
                             "vertex index %lld out of range (%zu vertices) in face %llu",
                             (long long)idx, o->nv, (unsigned long long)r);
                    return fail_here(s, at, msg);
                }
                o->poly[j] = (uint32_t)idx;
            }
            size_t add = (size_t)count - 2;
            if (o->nt > SIZE_MAX / 3 - add ||
                !mesh_grow((void **)&o->tri, &o->tcap, o->nt + add, 3 * sizeof(uint32_t)))
                return fail_here(s, at, "out of memory for triangles");
            uint32_t *t = o->tri + 3 * o->nt;
            for (size_t j = 1; j + 1 < (size_t)count; j++) {
                t[0] = o->poly[0];
                t[1] = o->poly[j];
                t[2] = o->poly[j + 1];
                t += 3;
            }
            o->nt += add;
        }
    }
    return true;
}

bool mesh_load_ply(const char *path, tool_mesh *mesh, char *err, size_t err_size)
{
    memset(mesh, 0, sizeof *mesh);
    ply_state s = {.path = path, .err = err, .err_size = err_size};
    ply_out o = {0};
    bool ok = false;
    if (!read_all(&s))
        goto done;
    if (s.len == 0) {
        fail_line(&s, 1, "empty file");
        goto done;
    }
    if (!parse_header(&s))
        goto done;

    /* which elements and properties matter */
    const ply_elem *ve = NULL, *fe = NULL;
    int xyz[3] = {-1, -1, -1}, list = -1;
    for (size_t i = 0; i < s.nelems; i++) {
        if (strcmp(s.elems[i].name, "vertex") == 0)
            ve = &s.elems[i];
        else if (strcmp(s.elems[i].name, "face") == 0)
            fe = &s.elems[i];
    }
    if (!ve) {
        fail_line(&s, s.line, "no 'vertex' element in the header");
        goto done;
    }
    for (int k = 0; k < 3; k++) {
        static const char *names[3] = {"x", "y", "z"};
        xyz[k] = find_prop(ve, names[k]);
        if (xyz[k] < 0) {
            fail_line(&s, ve->line, "element 'vertex' has no property '%s'", names[k]);
            goto done;
        }
        if (ve->props[xyz[k]].count_type >= 0) {
            fail_line(&s, ve->line, "vertex property '%s' is a list", names[k]);
            goto done;
        }
    }
    if (fe) {
        list = find_prop(fe, "vertex_indices");
        if (list < 0)
            list = find_prop(fe, "vertex_index");
        if (list < 0 || fe->props[list].count_type < 0) {
            fail_line(&s, fe->line, "element 'face' has no list property 'vertex_indices'");
            goto done;
        }
        if (!is_int_type(fe->props[list].type)) {
            fail_line(&s, fe->line, "face vertex indices are not of an integer type");
            goto done;
        }
    }
    /* the claimed counts must fit in what follows the header */
    uint64_t remaining = s.len - s.pos, need = 0;
    for (size_t i = 0; i < s.nelems; i++) {
        const ply_elem *e = &s.elems[i];
        uint64_t rec = min_record(&s, e, e == fe ? list : -1);
        if (e->count > 0 && rec == 0) {
            fail_line(&s, e->line, "element '%.40s' has %llu records but no properties", e->name,
                      (unsigned long long)e->count);
            goto done;
        }
        /* ascii: the last value needs no separator */
        uint64_t avail = remaining + (s.format == PF_ASCII ? 1 : 0);
        if (e->count > 0 && (e->count > avail / rec || need + e->count * rec > avail)) {
            fail_line(&s, e->line,
                      "element '%.40s' claims %llu records, more than the %llu bytes after the "
                      "header can hold (truncated file or bad count)",
                      e->name, (unsigned long long)e->count, (unsigned long long)remaining);
            goto done;
        }
        need += e->count * rec;
    }
    if (ve->count > UINT32_MAX) {
        fail_line(&s, ve->line, "too many vertices (%llu; at most 2^32-1)",
                  (unsigned long long)ve->count);
        goto done;
    }
    if (ve->count && !(o.v = malloc((size_t)ve->count * 3 * sizeof(float)))) {
        fail_line(&s, ve->line, "out of memory for %llu vertices", (unsigned long long)ve->count);
        goto done;
    }
    if (fe && fe->count &&
        !mesh_grow((void **)&o.tri, &o.tcap, (size_t)fe->count, 3 * sizeof(uint32_t))) {
        fail_line(&s, fe->line, "out of memory for %llu faces", (unsigned long long)fe->count);
        goto done;
    }
    /* data: the vertex count is known from the header, so faces may come first */
    size_t nv_claim = (size_t)ve->count;
    o.nv = nv_claim;
    s.line++; /* ascii: data starts on the line after end_header */
    for (size_t i = 0; i < s.nelems; i++) {
        const ply_elem *e = &s.elems[i];
        s.elem_name = e->name;
        if (e == ve) {
            if (!read_vertices(&s, e, xyz, &o))
                goto done;
        } else if (e == fe) {
            if (!read_faces(&s, e, list, &o))
                goto done;
        } else {
            for (uint64_t r = 0; r < e->count; r++) {
                s.record = r;
                for (size_t j = 0; j < e->nprops; j++)
                    if (!skip_prop(&s, &e->props[j]))
                        goto done;
            }
        }
    }
    mesh->vertices = o.v;
    mesh->vertex_count = nv_claim;
    mesh->indices = o.tri;
    mesh->triangle_count = o.nt;
    o.v = NULL;
    o.tri = NULL;
    ok = true;
done:
    free(o.v);
    free(o.tri);
    free(o.poly);
    for (size_t i = 0; i < s.nelems; i++)
        free(s.elems[i].props);
    free(s.elems);
    free(s.buf);
    return ok;
}
