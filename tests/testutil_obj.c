/*
 * testutil_obj.c — the tests' reader for the shared scenes' gzipped OBJ
 * files (the library itself never parses files; the tool's full loader is
 * not linked into the library tests).
 */
#include "testutil.h"

#include <zlib.h>

static bool grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return true;
    size_t c = *cap ? 2 * *cap : 4096;
    while (c < need)
        c *= 2;
    void *q = realloc(*p, c * elem);
    if (!q)
        return false;
    *p = q;
    *cap = c;
    return true;
}

bool tu_load_obj_gz(const char *path, float **verts, size_t *nv, uint32_t **tris, size_t *nt)
{
    *verts = NULL, *tris = NULL, *nv = *nt = 0;
    gzFile f = gzopen(path, "rb");
    if (!f)
        return false;
    float *v = NULL;
    uint32_t *ix = NULL;
    size_t vn = 0, tn = 0, vcap = 0, tcap = 0;
    char line[4096];
    bool ok = true;
    while (ok && gzgets(f, line, sizeof line)) {
        char *p = line;
        while (*p == ' ' || *p == '\t')
            p++;
        if (p[0] == 'v' && (p[1] == ' ' || p[1] == '\t')) {
            ok = grow((void **)&v, &vcap, vn + 1, 3 * sizeof *v);
            char *e = p + 1;
            for (int k = 0; ok && k < 3; k++) {
                char *s = e;
                v[3 * vn + (size_t)k] = strtof(s, &e);
                ok = e != s;
            }
            vn++;
        } else if (p[0] == 'f' && (p[1] == ' ' || p[1] == '\t')) {
            uint32_t c[64];
            int n = 0;
            char *e = p + 1;
            for (;;) {
                char *s = e;
                long i = strtol(s, &e, 10);
                if (e == s)
                    break;
                while (*e && *e != ' ' && *e != '\t' && *e != '\r' && *e != '\n')
                    e++; /* skip /vt/vn */
                long idx = i > 0 ? i - 1 : (long)vn + i;
                if (i == 0 || idx < 0 || n == 64) {
                    ok = false;
                    break;
                }
                c[n++] = (uint32_t)idx;
            }
            for (int j = 1; ok && j + 1 < n; j++) { /* fan, as PROTOCOL.md numbers triangles */
                ok = grow((void **)&ix, &tcap, tn + 1, 3 * sizeof *ix);
                if (ok) {
                    ix[3 * tn] = c[0], ix[3 * tn + 1] = c[j], ix[3 * tn + 2] = c[j + 1];
                    tn++;
                }
            }
        }
    }
    gzclose(f);
    for (size_t i = 0; ok && i < 3 * tn; i++)
        ok = ix[i] < vn;
    if (!ok || tn == 0) {
        free(v);
        free(ix);
        return false;
    }
    *verts = v, *nv = vn, *tris = ix, *nt = tn;
    return true;
}
