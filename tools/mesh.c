/*
 * mesh.c — mesh_load: pick the parser by content (a "ply" first line means
 * PLY, anything else is OBJ; zlib's gzread sees through gzip either way),
 * plus the helpers both parsers share: the correctly rounded float parser,
 * error formatting and overflow-checked array growth.
 */
#include "mesh.h"

#include <errno.h>
#include <float.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

void mesh_error(char *err, size_t err_size, const char *fmt, ...)
{
    if (!err || err_size == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, err_size, fmt, ap);
    va_end(ap);
}

bool mesh_grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return true;
    size_t n = *cap < 1024 ? 1024 : *cap;
    while (n < need) {
        if (n > SIZE_MAX / 2)
            n = need;
        else
            n *= 2;
    }
    if (elem != 0 && n > SIZE_MAX / elem)
        return false;
    void *q = realloc(*p, n * elem);
    if (!q)
        return false;
    *p = q;
    *cap = n;
    return true;
}

void mesh_free(tool_mesh *mesh)
{
    if (!mesh)
        return;
    free(mesh->vertices);
    free(mesh->indices);
    memset(mesh, 0, sizeof *mesh);
}

bool mesh_load(const char *path, tool_mesh *mesh, char *err, size_t err_size)
{
    memset(mesh, 0, sizeof *mesh);
    if (err && err_size)
        err[0] = '\0';
    errno = 0;
    gzFile f = gzopen(path, "rb");
    if (!f) {
        mesh_error(err, err_size, "%s: cannot open: %s", path,
                   errno ? strerror(errno) : "out of memory");
        return false;
    }
    char head[5] = {0};
    int n = gzread(f, head, 5);
    int zerr = Z_OK;
    const char *zmsg = gzerror(f, &zerr);
    if (n < 0 || (n < 5 && zerr != Z_OK)) {
        mesh_error(err, err_size, "%s: read error: %s", path, zmsg);
        gzclose(f);
        return false;
    }
    gzclose(f);
    if (n == 0) {
        mesh_error(err, err_size, "%s:1: empty file", path);
        return false;
    }
    bool ply = n >= 4 && memcmp(head, "ply", 3) == 0 &&
               (head[3] == '\n' || (head[3] == '\r' && n == 5 && head[4] == '\n'));
    return ply ? mesh_load_ply(path, mesh, err, err_size)
               : mesh_load_obj(path, mesh, err, err_size);
}

/* ------------------------------------------------------------ floats */

/*
 * Fast path (Clinger): a decimal with at most 19 significant digits whose
 * value is m * 10^e with m <= 2^53 and |e| <= 22 is computed exactly-rounded
 * in double by one multiplication or division of two exact doubles.  The
 * float nearest to the decimal is then the float nearest to that double,
 * unless the double lies exactly on a midpoint between two floats (every
 * such midpoint is a double, so rounding to double never crosses one, but it
 * may land on one): then, and for subnormal or overflowing results, strtof
 * decides.  This needs IEEE double arithmetic without excess precision.
 */
static const double pow10_exact[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                       1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

static inline bool is_digit(char c) { return c >= '0' && c <= '9'; }

/* characters strtof might still consume after a plain decimal */
static inline bool may_continue_number(char c)
{
    return is_digit(c) || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '.' ||
           c == '+' || c == '-';
}

static const char *slow_float(const char *p, float *out)
{
    char *end;
    float v = strtof(p, &end);
    if (end == p)
        return NULL;
    *out = v;
    return end;
}

const char *mesh_parse_float(const char *p, float *out)
{
#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
    return slow_float(p, out);
#else
    const char *s = p;
    bool neg = false;
    if (*s == '-') {
        neg = true;
        s++;
    } else if (*s == '+') {
        s++;
    }
    uint64_t m = 0;
    int nd = 0, dexp = 0;
    bool any = false;
    while (*s == '0') {
        s++;
        any = true;
    }
    while (is_digit(*s)) {
        if (nd == 19)
            return slow_float(p, out);
        m = m * 10 + (uint64_t)(*s - '0');
        nd++;
        s++;
        any = true;
    }
    if (*s == '.') {
        s++;
        if (m == 0) {
            while (*s == '0') {
                dexp--;
                s++;
                any = true;
            }
        }
        while (is_digit(*s)) {
            if (nd == 19)
                return slow_float(p, out);
            m = m * 10 + (uint64_t)(*s - '0');
            nd++;
            dexp--;
            s++;
            any = true;
        }
    }
    if (!any)
        return slow_float(p, out); /* "inf", "nan", ".", "-", ... */
    if (*s == 'e' || *s == 'E') {
        const char *e = s + 1;
        bool eneg = false;
        if (*e == '-') {
            eneg = true;
            e++;
        } else if (*e == '+') {
            e++;
        }
        if (!is_digit(*e))
            return slow_float(p, out);
        int ev = 0;
        while (is_digit(*e)) {
            if (ev < 100000)
                ev = ev * 10 + (*e - '0');
            e++;
        }
        dexp += eneg ? -ev : ev;
        s = e;
    }
    if (may_continue_number(*s))
        return slow_float(p, out);
    if (m == 0) {
        *out = neg ? -0.0f : 0.0f;
        return s;
    }
    if (m > (UINT64_C(1) << 53) || dexp < -22 || dexp > 22)
        return slow_float(p, out);
    double d = dexp >= 0 ? (double)m * pow10_exact[dexp] : (double)m / pow10_exact[-dexp];
    if (d < (double)FLT_MIN || d > (double)FLT_MAX)
        return slow_float(p, out);
    uint64_t bits;
    memcpy(&bits, &d, sizeof bits);
    if ((bits & ((UINT64_C(1) << 29) - 1)) == (UINT64_C(1) << 28))
        return slow_float(p, out); /* exactly between two floats */
    float f = (float)d;
    *out = neg ? -f : f;
    return s;
#endif
}
