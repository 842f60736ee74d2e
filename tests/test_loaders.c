/*
 * test_loaders.c — the tools' mesh loaders (tools/mesh.c, obj_load.c,
 * ply_load.c): every OBJ face form, negative and forward indices, fan
 * order, line endings, comments, gzip; PLY ascii and binary (both
 * endiannesses) with float/double coordinates, assorted list and skipped
 * property types; the shared scenes' counts and bounds; every kind of bad
 * file (the message must name the file and the line or byte offset); and
 * random garbage, mutations and truncations that must never crash.
 *
 * Fixtures are written at run time into a fresh temporary directory.
 */
#define _POSIX_C_SOURCE 200809L

#include "mesh.h"
#include "testutil.h"

#include <stdarg.h>
#include <unistd.h>
#include <zlib.h>

static char tmpdir[256];
static int nfix;

/* ------------------------------------------------------------ fixtures */

static const char *fixture_path(const char *name)
{
    static char path[8][512];
    char *p = path[nfix++ % 8];
    snprintf(p, 512, "%s/%s", tmpdir, name);
    return p;
}

static const char *write_bytes(const char *name, const void *data, size_t len)
{
    const char *p = fixture_path(name);
    FILE *f = fopen(p, "wb");
    CHECK_MSG(f != NULL, "cannot write %s", p);
    if (f) {
        if (len)
            fwrite(data, 1, len, f);
        fclose(f);
    }
    return p;
}

static const char *write_text(const char *name, const char *text)
{
    return write_bytes(name, text, strlen(text));
}

static const char *write_gz(const char *name, const void *data, size_t len)
{
    const char *p = fixture_path(name);
    gzFile f = gzopen(p, "wb");
    CHECK(f != NULL);
    if (f) {
        if (len)
            CHECK(gzwrite(f, data, (unsigned)len) == (int)len);
        gzclose(f);
    }
    return p;
}

/* a growing byte buffer for binary fixtures */
typedef struct bytes {
    unsigned char *p;
    size_t n, cap;
} bytes;

static void put(bytes *b, const void *d, size_t n)
{
    if (b->n + n > b->cap) {
        b->cap = (b->n + n) * 2 + 64;
        b->p = realloc(b->p, b->cap);
        if (!b->p)
            abort();
    }
    memcpy(b->p + b->n, d, n);
    b->n += n;
}

static void puts_(bytes *b, const char *s) { put(b, s, strlen(s)); }

static void putf(bytes *b, const char *fmt, ...)
{
    char tmp[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    puts_(b, tmp);
}

/* an n-byte integer or IEEE value in the given byte order */
static void put_uint(bytes *b, uint64_t v, int size, bool be)
{
    unsigned char t[8];
    for (int i = 0; i < size; i++)
        t[be ? size - 1 - i : i] = (unsigned char)(v >> (8 * i));
    put(b, t, (size_t)size);
}
static void put_f32(bytes *b, float f, bool be)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put_uint(b, u, 4, be);
}
static void put_f64(bytes *b, double d, bool be)
{
    uint64_t u;
    memcpy(&u, &d, 8);
    put_uint(b, u, 8, be);
}

/* ------------------------------------------------------------- helpers */

static bool load(const char *path, tool_mesh *m, char *err, size_t n)
{
    bool ok = mesh_load(path, m, err, n);
    if (!ok)
        CHECK_MSG(m->vertices == NULL && m->indices == NULL && m->vertex_count == 0 &&
                      m->triangle_count == 0,
                  "failed load left data in the mesh");
    return ok;
}

#define LOAD_OK(path, m)                                                                          \
    do {                                                                                          \
        char e_[1024];                                                                            \
        bool ok_ = load((path), (m), e_, sizeof e_);                                              \
        CHECK_MSG(ok_, "loading %s failed: %s", (path), e_);                                      \
    } while (0)

/* the load must fail with a message naming the file and containing `where`
 * (e.g. ":3:" or "byte offset 42") and `what` */
static void expect_fail_at(const char *file, int line, const char *path, const char *where,
                           const char *what)
{
    tool_mesh m;
    char err[1024] = "";
    bool ok = load(path, &m, err, sizeof err);
    tu_checks++;
    if (ok) {
        tu_fail(file, line, "%s loaded but should fail (%s)", path, what);
        mesh_free(&m);
        return;
    }
    tu_checks++;
    if (!strstr(err, path) || (where && !strstr(err, where)) || (what && !strstr(err, what)))
        tu_fail(file, line, "message '%s' lacks the file, '%s' or '%s'", err, where ? where : "",
                what ? what : "");
}
#define EXPECT_FAIL(path, where, what) expect_fail_at(__FILE__, __LINE__, path, where, what)

static void check_tri(const tool_mesh *m, size_t t, uint32_t a, uint32_t b, uint32_t c)
{
    tu_checks++;
    if (t >= m->triangle_count) {
        tu_fail(__FILE__, __LINE__, "triangle %zu missing (%zu)", t, m->triangle_count);
        return;
    }
    const uint32_t *i = m->indices + 3 * t;
    if (i[0] != a || i[1] != b || i[2] != c)
        tu_fail(__FILE__, __LINE__, "triangle %zu is (%u %u %u), expected (%u %u %u)", t, i[0],
                i[1], i[2], a, b, c);
}

static bool same_mesh(const tool_mesh *a, const tool_mesh *b)
{
    return a->vertex_count == b->vertex_count && a->triangle_count == b->triangle_count &&
           (a->vertex_count == 0 ||
            memcmp(a->vertices, b->vertices, a->vertex_count * 3 * sizeof(float)) == 0) &&
           (a->triangle_count == 0 ||
            memcmp(a->indices, b->indices, a->triangle_count * 3 * sizeof(uint32_t)) == 0);
}

/* --------------------------------------------------------------- OBJ */

static const char *obj_forms = "# every corner form\n"
                               "v 0 0 0\n"
                               "v 1 0 0\n"
                               "v 0 1 0\n"
                               "v 1 1 0\n"
                               "vt 0 0\nvt 1 0\nvt 0 1\n"
                               "vn 0 0 1\n"
                               "f 1 2 3\n"
                               "f 1/1 2/2 4/3\n"
                               "f 2//1 4//1 3//1\n"
                               "f 4/3/1 3/2/1 1/1/1\n"
                               "f -4/-3/-1 -1//-1 -2/1\n";

static void test_obj_forms(void)
{
    tool_mesh m;
    LOAD_OK(write_text("forms.obj", obj_forms), &m);
    CHECK(m.vertex_count == 4);
    CHECK(m.triangle_count == 5);
    check_tri(&m, 0, 0, 1, 2);
    check_tri(&m, 1, 0, 1, 3);
    check_tri(&m, 2, 1, 3, 2);
    check_tri(&m, 3, 3, 2, 0);
    check_tri(&m, 4, 0, 3, 2);
    CHECK_FEQ(m.vertices[3], 1.0f);
    CHECK_FEQ(m.vertices[10], 1.0f);
    mesh_free(&m);
    CHECK(m.vertices == NULL && m.vertex_count == 0);
}

static void test_obj_negative_and_forward(void)
{
    tool_mesh m;
    /* relative indices count the v lines read so far; positive ones may
     * point forward */
    LOAD_OK(write_text("neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                  "f -3 -2 -1\n"
                                  "f 5 4 -1\n" /* forward 5, 4 */
                                  "v 0 0 1\nv 1 1 1\n"
                                  "f -1 -2 -5\n"),
            &m);
    CHECK(m.vertex_count == 5);
    CHECK(m.triangle_count == 3);
    check_tri(&m, 0, 0, 1, 2);
    check_tri(&m, 1, 4, 3, 2);
    check_tri(&m, 2, 4, 3, 0);
    mesh_free(&m);

    /* faces before every vertex */
    LOAD_OK(write_text("fwd.obj", "f 1 2 3 4\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"), &m);
    CHECK(m.vertex_count == 4 && m.triangle_count == 2);
    check_tri(&m, 0, 0, 1, 2);
    check_tri(&m, 1, 0, 2, 3);
    mesh_free(&m);
}

static void test_obj_polygons(void)
{
    tool_mesh m;
    /* fan (c0, cj, cj+1) and prim order across faces */
    LOAD_OK(write_text("poly.obj", "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nv 5 5 5\n"
                                   "f 1 2 3 4 5\n"
                                   "f 6 1 2\n"
                                   "f 2 3 4 5\n"),
            &m);
    CHECK(m.triangle_count == 6);
    check_tri(&m, 0, 0, 1, 2);
    check_tri(&m, 1, 0, 2, 3);
    check_tri(&m, 2, 0, 3, 4);
    check_tri(&m, 3, 5, 0, 1);
    check_tri(&m, 4, 1, 2, 3);
    check_tri(&m, 5, 1, 3, 4);
    mesh_free(&m);
}

static void test_obj_whitespace_comments(void)
{
    tool_mesh m;
    const char *text = "# header comment\r\n"
                       "mtllib x.mtl\r\n"
                       "o thing\r\n"
                       "g group\r\n"
                       "  \t v\t0.5  -1.25\t2e1 1.0 0.2 0.3\r\n" /* extra numbers ignored */
                       "v 1 0 0 # trailing comment\r\n"
                       "v 0 1 0#glued comment\r\n"
                       "vp 1 2 3\r\n"
                       "vt 0.1 0.2\r\n"
                       "s off\r\n"
                       "usemtl m\r\n"
                       "l 1 2\r\n"
                       "fo 9 9 9\r\n"  /* not an f line */
                       "vv 1 2\r\n"    /* not a v line */
                       "# f 9 9 9\r\n" /* commented out */
                       "\r\n"
                       "   \r\n"
                       "f 1 2 3 # tri\r\n"
                       "f\t3 2 1#x\r\n"
                       "f 1 3 2"; /* no final newline */
    LOAD_OK(write_text("ws.obj", text), &m);
    CHECK(m.vertex_count == 3);
    CHECK(m.triangle_count == 3);
    if (m.vertex_count == 3) {
        CHECK_FEQ(m.vertices[0], 0.5f);
        CHECK_FEQ(m.vertices[1], -1.25f);
        CHECK_FEQ(m.vertices[2], 20.0f);
        CHECK_FEQ(m.vertices[3], 1.0f);
        CHECK_FEQ(m.vertices[7], 1.0f);
    }
    check_tri(&m, 0, 0, 1, 2);
    check_tri(&m, 1, 2, 1, 0);
    check_tri(&m, 2, 0, 2, 1);
    mesh_free(&m);

    /* a file with no v or f lines is a valid empty mesh */
    LOAD_OK(write_text("nothing.obj", "# just a comment\ng x\n"), &m);
    CHECK(m.vertex_count == 0 && m.triangle_count == 0);
    mesh_free(&m);
}

/* strtof rounding, including the cases a naive parser gets wrong */
static void test_obj_rounding(void)
{
    static const char *nums[] = {
        "0.1", "-0.044779", "16777217", "16777219", "33554434", "1e-45", "1.4e-45",
        "3.4028235e38", "-0", "+7", ".5", "5.", "1E3", "1e+3", "123456789012345678901234",
        "0.000000000000000000000000000000000000011754943", "1.00000005960464477539062",
        "1.0000000596046447753906251", "0x1.8p1", "7.038531e-26", "4.9406564584124654e-324",
        "0.0000001", "2.7182818284590452353602874713527",
    };
    size_t n = sizeof nums / sizeof nums[0];
    bytes b = {0};
    for (size_t i = 0; i < n; i++)
        putf(&b, "v %s %s 1\n", nums[i], nums[n - 1 - i]);
    puts_(&b, "f 1 2 3\n");
    put(&b, "", 1);
    tool_mesh m;
    LOAD_OK(write_text("round.obj", (const char *)b.p), &m);
    CHECK(m.vertex_count == n);
    for (size_t i = 0; i < n && m.vertex_count == n; i++) {
        float a = strtof(nums[i], NULL), c = strtof(nums[n - 1 - i], NULL);
        CHECK_MSG(memcmp(&m.vertices[3 * i], &a, 4) == 0, "%s -> %a, strtof %a", nums[i],
                  m.vertices[3 * i], a);
        CHECK_MSG(memcmp(&m.vertices[3 * i + 1], &c, 4) == 0, "%s -> %a, strtof %a",
                  nums[n - 1 - i], m.vertices[3 * i + 1], c);
    }
    mesh_free(&m);
    free(b.p);

    /* mesh_parse_float against strtof on random decimals (bitwise) */
    tu_rng r;
    tu_seed(&r, 12345, 1);
    long bad = 0;
    for (int it = 0; it < 200000; it++) {
        char s[64];
        int len = 0;
        if (tu_next(&r) & 1)
            s[len++] = '-';
        int nd = 1 + (int)(tu_next(&r) % ((tu_next(&r) & 1) ? 9 : 21));
        int dot = (int)(tu_next(&r) % (unsigned)(nd + 1));
        for (int i = 0; i < nd; i++) {
            if (i == dot)
                s[len++] = '.';
            s[len++] = (char)('0' + tu_next(&r) % 10);
        }
        if (tu_next(&r) % 3 == 0)
            len += snprintf(s + len, sizeof s - (size_t)len, "e%d", (int)(tu_next(&r) % 100) - 50);
        s[len] = '\0';
        float a = -1, c;
        char *e;
        c = strtof(s, &e);
        const char *pe = mesh_parse_float(s, &a);
        if (pe != e || memcmp(&a, &c, 4) != 0) {
            if (bad++ < 5)
                CHECK_MSG(0, "mesh_parse_float(%s) = %a, strtof %a", s, a, c);
        }
    }
    CHECK(bad == 0);
}

static void test_obj_gzip(void)
{
    tool_mesh a, b;
    const char *plain = write_text("forms2.obj", obj_forms);
    const char *gz = write_gz("forms.obj.gz", obj_forms, strlen(obj_forms));
    const char *gzname = write_gz("forms_gz_named.obj", obj_forms, strlen(obj_forms));
    const char *plain_gzname = write_text("plain_named.obj.gz", obj_forms);
    LOAD_OK(plain, &a);
    LOAD_OK(gz, &b);
    CHECK(same_mesh(&a, &b));
    mesh_free(&b);
    LOAD_OK(gzname, &b); /* content decides, not the name */
    CHECK(same_mesh(&a, &b));
    mesh_free(&b);
    LOAD_OK(plain_gzname, &b);
    CHECK(same_mesh(&a, &b));
    mesh_free(&b);
    mesh_free(&a);
}

/* a long file: crosses the reader's chunk boundaries with lines split
 * between chunks */
static void test_obj_large(void)
{
    bytes b = {0};
    size_t nv = 300000;
    for (size_t i = 0; i < nv; i++)
        putf(&b, "v %zu.%03zu %zu -%zue-3\n", i, i % 1000, i * 7, i);
    for (size_t i = 0; i + 2 < nv; i += 2)
        putf(&b, "f %zu %zu/1 %zu//3\n", i + 1, i + 2, i + 3);
    const char *p = write_bytes("large.obj", b.p, b.n);
    tool_mesh m;
    LOAD_OK(p, &m);
    CHECK(m.vertex_count == nv);
    CHECK(m.triangle_count == (nv - 1) / 2);
    bool good = m.vertex_count == nv;
    for (size_t i = 0; i < nv && good; i++) {
        char s[64];
        snprintf(s, sizeof s, "%zu.%03zu", i, i % 1000);
        float x = strtof(s, NULL), y = (float)(i * 7);
        snprintf(s, sizeof s, "-%zue-3", i);
        float z = strtof(s, NULL);
        if (m.vertices[3 * i] != x || m.vertices[3 * i + 1] != y ||
            memcmp(&m.vertices[3 * i + 2], &z, 4) != 0)
            good = false;
    }
    CHECK(good);
    check_tri(&m, 1000, 2000, 2001, 2002);
    mesh_free(&m);
    free(b.p);
}

static void test_obj_errors(void)
{
    const char *p;
    p = write_text("e_few.obj", "v 0 0 0\n# ok\nv 1 2\n");
    EXPECT_FAIL(p, ":3:", "fewer than 3");
    p = write_text("e_few2.obj", "v 0 0 0\nv 1 2 # 3\n");
    EXPECT_FAIL(p, ":2:", "fewer than 3");
    p = write_text("e_nan.obj", "v 0 0 0\nv 1 2 nan\n");
    EXPECT_FAIL(p, ":2:", "non-finite");
    p = write_text("e_inf.obj", "v 0 0 0\nv 1 2 3\n\nv -inf 0 0\n");
    EXPECT_FAIL(p, ":4:", "non-finite");
    p = write_text("e_ovf.obj", "v 1e39 0 0\n");
    EXPECT_FAIL(p, ":1:", "coordinate 1e39 (infinite, NaN or beyond");
    p = write_text("e_junk.obj", "v 0 0 0\nv 1 2 3x\n");
    EXPECT_FAIL(p, ":2:", "malformed");
    p = write_text("e_zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 0 1 2\n");
    EXPECT_FAIL(p, ":5:", "index 0");
    p = write_text("e_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\nf 1 2 3\n# end\n");
    EXPECT_FAIL(p, ":5:", "out of range");
    p = write_text("e_range2.obj", "f 1 2 3\nf 1 2 9\nf 1 2 7\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                   "v 0 1 0\nv 0 1 0\nv 0 1 0\nv 0 1 0\nv 0 1 0\n");
    EXPECT_FAIL(p, ":2:", "index 9"); /* the first offender; 7 is fine */
    p = write_text("e_rel.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
    EXPECT_FAIL(p, ":4:", "out of range");
    p = write_text("e_two.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n");
    EXPECT_FAIL(p, ":4:", "fewer than 3");
    p = write_text("e_two2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 # 3\n");
    EXPECT_FAIL(p, ":4:", "fewer than 3");
    p = write_text("e_none.obj", "v 0 0 0\nf\n");
    EXPECT_FAIL(p, ":2:", "fewer than 3");
    p = write_text("e_slash.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/ 2 3\n");
    EXPECT_FAIL(p, ":4:", "malformed");
    p = write_text("e_slash2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/2/ 2 3\n");
    EXPECT_FAIL(p, ":4:", "malformed");
    p = write_text("e_slash3.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1///2 2 3\n");
    EXPECT_FAIL(p, ":4:", "malformed");
    p = write_text("e_alpha.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf a b c\n");
    EXPECT_FAIL(p, ":4:", "malformed");
    p = write_text("e_float.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1.5 2 3\n");
    EXPECT_FAIL(p, ":4:", "malformed");
    p = write_text("e_huge.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 99999999999999999999999 1 2\n");
    EXPECT_FAIL(p, ":4:", "out of range");
    p = write_text("e_huge2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -99999999999999999999999\n");
    EXPECT_FAIL(p, ":4:", "out of range");
    p = write_bytes("e_empty.obj", "", 0);
    EXPECT_FAIL(p, ":1:", "empty");
    p = write_bytes("e_nul.obj", "v 0 0 0\nv 1\0 0 0\n", 17);
    EXPECT_FAIL(p, ":2:", "NUL");
    EXPECT_FAIL(fixture_path("does_not_exist.obj"), NULL, "cannot open");

    /* a truncated gzip stream is a read error, not a short mesh */
    bytes b = {0};
    for (int i = 0; i < 20000; i++)
        putf(&b, "v %d %d %d\n", i, i + 1, i + 2);
    const char *gz = write_gz("trunc_src.obj.gz", b.p, b.n);
    FILE *f = fopen(gz, "rb");
    unsigned char buf[1 << 16];
    size_t n = f ? fread(buf, 1, sizeof buf, f) : 0;
    if (f)
        fclose(f);
    CHECK(n > 100 && n < sizeof buf);
    p = write_bytes("e_trunc.obj.gz", buf, n / 2);
    EXPECT_FAIL(p, NULL, "read error");
    free(b.p);
}

/* --------------------------------------------------------------- PLY */

/* the reference mesh every PLY fixture describes: a square (quad) and a
 * pentagon, 7 vertices */
static const float ply_v[7][3] = {
    {0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.1f, -2.5f, 3e-3f}, {1e10f, -7.25f, 0.5f},
    {-0.333333343f, 2, 1e-30f},
};
static const uint32_t ply_tri[5][3] = {{0, 1, 2}, {0, 2, 3}, {6, 5, 4}, {6, 4, 0}, {6, 0, 1}};

static void check_ply_mesh(const char *path)
{
    tool_mesh m;
    char err[1024];
    bool ok = load(path, &m, err, sizeof err);
    CHECK_MSG(ok, "%s: %s", path, err);
    if (!ok)
        return;
    CHECK_MSG(m.vertex_count == 7, "%s: %zu vertices", path, m.vertex_count);
    CHECK_MSG(m.triangle_count == 5, "%s: %zu triangles", path, m.triangle_count);
    if (m.vertex_count == 7)
        CHECK_MSG(memcmp(m.vertices, ply_v, sizeof ply_v) == 0, "%s: vertices differ", path);
    if (m.triangle_count == 5)
        CHECK_MSG(memcmp(m.indices, ply_tri, sizeof ply_tri) == 0, "%s: triangles differ", path);
    mesh_free(&m);
}

/* ascii with everything to skip: comments, obj_info, extra scalar and
 * list properties, an extra element before and after, uchar/int lists */
static void make_ply_ascii(bytes *b)
{
    puts_(b, "ply\r\n"
             "format ascii 1.0\r\n"
             "comment made by test_loaders\n"
             "obj_info nothing\n"
             "element material 2\n"
             "property list uchar float rgb\n"
             "property int id\n"
             "element vertex 7\n"
             "property float32 x\n"
             "property uchar red\n"
             "property float y\n"
             "property list ushort double tex\n"
             "property double z\n"
             "property short s\n"
             "element face 2\n"
             "property uchar flags\n"
             "property list uchar int vertex_indices\n"
             "property list int uint extra\n"
             "element edge 1\n"
             "property int vertex1\n"
             "property int vertex2\n"
             "end_header\n");
    puts_(b, "3 0.5 0.25 1 7\n0 -8\n");
    for (int i = 0; i < 7; i++) /* the shortest round-trip text of each float */
        putf(b, "%.9g %d %.9g 2 1.5 -2 %.9g -%d\n", ply_v[i][0], i * 30, ply_v[i][1], ply_v[i][2],
             i);
    puts_(b, "1 4 0 1 2 3 0\n"
             "   255 5 6 5 4 0 1 2 100 200\r\n"
             "0 1\n");
}

/* binary: doubles or floats, int or uchar/uint lists, extra properties of
 * every size, an extra element with a list, faces before vertices */
static void make_ply_binary(bytes *b, bool be, bool dbl, bool faces_first)
{
    putf(b, "ply\nformat %s 1.0\ncomment binary fixture\n",
         be ? "binary_big_endian" : "binary_little_endian");
    const char *ct = dbl ? "double" : "float";
    char vhead[512], fhead[256];
    snprintf(vhead, sizeof vhead,
             "element vertex 7\nproperty char a\nproperty %s x\nproperty %s y\n"
             "property list uint8 int16 l\nproperty %s z\nproperty ushort u\nproperty double w\n",
             ct, ct, ct);
    snprintf(fhead, sizeof fhead, "element face 2\nproperty list %s vertex_index\nproperty int id\n",
             dbl ? "int int" : "uchar uint");
    puts_(b, "element other 1\nproperty list int uchar stuff\nproperty float f\n");
    puts_(b, faces_first ? fhead : vhead);
    puts_(b, faces_first ? vhead : fhead);
    puts_(b, "end_header\n");
    /* other */
    put_uint(b, 3, 4, be);
    put_uint(b, 0xab, 1, be);
    put_uint(b, 0xcd, 1, be);
    put_uint(b, 0xef, 1, be);
    put_f32(b, 1.5f, be);
    for (int pass = 0; pass < 2; pass++) {
        if ((pass == 0) == faces_first) {
            static const int poly[2][6] = {{0, 1, 2, 3}, {6, 5, 4, 0, 1}};
            for (int f = 0; f < 2; f++) {
                int n = f == 0 ? 4 : 5;
                put_uint(b, (uint64_t)n, dbl ? 4 : 1, be);
                for (int j = 0; j < n; j++)
                    put_uint(b, (uint64_t)poly[f][j], 4, be);
                put_uint(b, (uint64_t)(int64_t)-f, 4, be);
            }
        } else {
            for (int i = 0; i < 7; i++) {
                put_uint(b, (uint64_t)(int64_t)-i, 1, be);
                for (int k = 0; k < 2; k++) {
                    if (dbl)
                        put_f64(b, (double)ply_v[i][k], be);
                    else
                        put_f32(b, ply_v[i][k], be);
                }
                put_uint(b, (uint64_t)i % 3, 1, be);
                for (int j = 0; j < i % 3; j++)
                    put_uint(b, 0x8000u + (unsigned)j, 2, be);
                if (dbl)
                    put_f64(b, (double)ply_v[i][2], be);
                else
                    put_f32(b, ply_v[i][2], be);
                put_uint(b, 65535, 2, be);
                put_f64(b, -1.0 / 3, be);
            }
        }
    }
}

static void test_ply_good(void)
{
    bytes b = {0};
    make_ply_ascii(&b);
    check_ply_mesh(write_bytes("a.ply", b.p, b.n));
    check_ply_mesh(write_gz("a.ply.gz", b.p, b.n));
    free(b.p);
    for (int be = 0; be < 2; be++)
        for (int dbl = 0; dbl < 2; dbl++)
            for (int ff = 0; ff < 2; ff++) {
                bytes c = {0};
                char name[64];
                make_ply_binary(&c, be, dbl, ff);
                snprintf(name, sizeof name, "b_%s_%s_%d.ply", be ? "be" : "le", dbl ? "d" : "f", ff);
                check_ply_mesh(write_bytes(name, c.p, c.n));
                if (be && dbl) {
                    snprintf(name, sizeof name, "b_%d.ply.gz", ff);
                    check_ply_mesh(write_gz(name, c.p, c.n));
                }
                free(c.p);
            }

    /* a double that is not a float is rounded to nearest */
    bytes d = {0};
    puts_(&d, "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\n"
              "property double y\nproperty double z\nend_header\n");
    double vals[9] = {0.1, 1.0 + 0x1p-24, 1.0 + 0x1.8p-24, -1e-300, 16777217.0, 3.4028235e38,
                      1e-40, -2.0 / 3, 5};
    for (int i = 0; i < 9; i++)
        put_f64(&d, vals[i], false);
    tool_mesh m;
    LOAD_OK(write_bytes("dbl.ply", d.p, d.n), &m);
    CHECK(m.vertex_count == 3 && m.triangle_count == 0);
    for (int i = 0; i < 9 && m.vertex_count == 3; i++) {
        float f = (float)vals[i];
        CHECK_MSG(memcmp(&m.vertices[i], &f, 4) == 0, "double %a -> %a, expected %a", vals[i],
                  m.vertices[i], f);
    }
    mesh_free(&m);
    free(d.p);

    /* ascii coordinates declared double are still rounded straight to float */
    LOAD_OK(write_text("adbl.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\n"
                                   "property double y\nproperty double z\nend_header\n"
                                   "1.00000005960464477539062 16777217 0.1\n"),
            &m);
    CHECK(m.vertex_count == 1);
    if (m.vertex_count == 1) {
        CHECK_FEQ(m.vertices[0], strtof("1.00000005960464477539062", NULL));
        CHECK_FEQ(m.vertices[1], 16777216.0f);
        CHECK_FEQ(m.vertices[2], 0.1f);
    }
    mesh_free(&m);
}

static const char *ply_head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                              "property float y\nproperty float z\nelement face 1\n"
                              "property list uchar int vertex_indices\nend_header\n";

static void test_ply_errors(void)
{
    char text[2048];
    const char *p;
    p = write_text("p_magic_only.ply", "ply\n");
    EXPECT_FAIL(p, ":2:", "truncated header");
    p = write_text("p_noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
    EXPECT_FAIL(p, ":5:", "end_header");
    p = write_text("p_fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
    EXPECT_FAIL(p, ":2:", "unknown PLY format");
    p = write_text("p_ver.ply", "ply\nformat ascii 2.0\nend_header\n");
    EXPECT_FAIL(p, ":2:", "version");
    p = write_text("p_nofmt.ply", "ply\nelement vertex 0\nproperty float x\nend_header\n");
    EXPECT_FAIL(p, ":4:", "format");
    p = write_text("p_kw.ply", "ply\nformat ascii 1.0\nelemnt vertex 3\nend_header\n");
    EXPECT_FAIL(p, ":3:", "unknown header keyword");
    p = write_text("p_prop1st.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n");
    EXPECT_FAIL(p, ":3:", "before any element");
    p = write_text("p_type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\n"
                                 "end_header\n0\n");
    EXPECT_FAIL(p, ":4:", "unknown property type");
    p = write_text("p_count.ply", "ply\nformat ascii 1.0\nelement vertex -1\nend_header\n");
    EXPECT_FAIL(p, ":3:", "bad element count");
    p = write_text("p_ctype.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                  "property float y\nproperty float z\nelement face 1\n"
                                  "property list float int vertex_indices\nend_header\n"
                                  "0 0 0\n0 0 0\n0 0 0\n3 0 1 2\n");
    EXPECT_FAIL(p, ":8:", "not an integer type");
    p = write_text("p_itype.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                  "property float y\nproperty float z\nelement face 1\n"
                                  "property list uchar float vertex_indices\nend_header\n"
                                  "0 0 0\n0 0 0\n0 0 0\n3 0 1 2\n");
    EXPECT_FAIL(p, ":7:", "not of an integer type");
    p = write_text("p_noy.ply", "ply\nformat ascii 1.0\ncomment\nelement vertex 1\n"
                                "property float x\nproperty float z\nend_header\n0 0\n");
    EXPECT_FAIL(p, ":4:", "no property 'y'");
    p = write_text("p_novert.ply", "ply\nformat ascii 1.0\nelement point 1\nproperty float x\n"
                                   "end_header\n0\n");
    EXPECT_FAIL(p, ":5:", "no 'vertex' element");
    p = write_text("p_nolist.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                   "property float y\nproperty float z\nelement face 1\n"
                                   "property int vertex_indices\nend_header\n0 0 0\n1\n");
    EXPECT_FAIL(p, ":7:", "vertex_indices");
    p = write_bytes("p_empty.ply", "", 0);
    EXPECT_FAIL(p, ":1:", "empty");

    /* absurd counts must fail before allocating */
    p = write_text("p_absurd.ply", "ply\nformat binary_little_endian 1.0\n"
                                   "element vertex 1000000000000000\nproperty float x\n"
                                   "property float y\nproperty float z\nend_header\n"
                                   "0123456789ab");
    EXPECT_FAIL(p, ":3:", "claims 1000000000000000");
    p = write_text("p_absurd2.ply", "ply\nformat ascii 1.0\n"
                                    "element vertex 18446744073709551615\nproperty float x\n"
                                    "property float y\nproperty float z\nend_header\n0 0 0\n");
    EXPECT_FAIL(p, ":3:", "claims");
    p = write_text("p_absurd3.ply", "ply\nformat binary_big_endian 1.0\n"
                                    "element vertex 3\nproperty float x\n"
                                    "property float y\nproperty float z\n"
                                    "element face 4000000000\nproperty list uchar int vertex_indices\n"
                                    "end_header\n0123456789ab0123456789ab0123456789ab");
    EXPECT_FAIL(p, ":7:", "claims 4000000000");
    p = write_text("p_noprops.ply", "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"
                                    "property float y\nproperty float z\nelement blob 99999999999\n"
                                    "end_header\n");
    EXPECT_FAIL(p, ":7:", "no properties");

    /* ascii data */
    snprintf(text, sizeof text, "%s0 0 0\n1 0 zz\n0 1 0\n3 0 1 2\n", ply_head);
    p = write_text("p_nonnum.ply", text);
    EXPECT_FAIL(p, ":11:", "malformed");
    snprintf(text, sizeof text, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ply_head);
    p = write_text("p_range.ply", text);
    EXPECT_FAIL(p, ":13:", "out of range");
    snprintf(text, sizeof text, "%s0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", ply_head);
    p = write_text("p_neg.ply", text);
    EXPECT_FAIL(p, ":13:", "out of range");
    snprintf(text, sizeof text, "%s0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n", ply_head);
    p = write_text("p_uchar.ply", text);
    EXPECT_FAIL(p, ":13:", "out of range for uchar");
    snprintf(text, sizeof text, "%s0.000 0 0\n1 0 0\n0 1 0\n2 0 1\n", ply_head);
    p = write_text("p_two.ply", text);
    EXPECT_FAIL(p, ":13:", "at least 3");
    snprintf(text, sizeof text, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n", ply_head);
    p = write_text("p_fidx.ply", text);
    EXPECT_FAIL(p, ":13:", "malformed");
    snprintf(text, sizeof text, "%s0.000 0.000 0.000\n1 0 0\n0 1 0\n3 0 1\n", ply_head);
    p = write_text("p_short.ply", text);
    EXPECT_FAIL(p, ":13:", "unexpected end of file");
    snprintf(text, sizeof text, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1\n", ply_head);
    p = write_text("p_short2.ply", text); /* caught by the size check */
    EXPECT_FAIL(p, ":7:", "claims 1 records");
    snprintf(text, sizeof text, "%s0 0 0\n1 0 0\n0 1 0\n255 0 1 2\n", ply_head);
    p = write_text("p_long.ply", text);
    EXPECT_FAIL(p, ":13:", "claims 255 corners");
    snprintf(text, sizeof text,
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uint int vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n\n4000000000 0 1 2\n");
    p = write_text("p_long2.ply", text);
    EXPECT_FAIL(p, ":14:", "claims 4000000000 corners");
    snprintf(text, sizeof text, "%s0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", ply_head);
    p = write_text("p_nan.ply", text);
    EXPECT_FAIL(p, ":11:", "non-finite");

    /* binary data: errors give the byte offset */
    static const char *bhead = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                               "property float x\nproperty float y\nproperty float z\n"
                               "element face 1\nproperty list uchar int vertex_indices\n"
                               "end_header\n";
    size_t h = strlen(bhead);
    bytes b = {0};
    puts_(&b, bhead);
    for (int i = 0; i < 9; i++)
        put_f32(&b, (float)i, false);
    put_uint(&b, 5, 1, false); /* a pentagon: longer than the minimum record */
    put_uint(&b, 0, 4, false);
    put_uint(&b, 1, 4, false);
    put_uint(&b, 2, 4, false);
    put_uint(&b, 0, 4, false);
    put_uint(&b, 3, 4, false); /* out of range at h + 36 + 1 + 16 */
    char where[64];
    snprintf(where, sizeof where, "byte offset %zu:", h + 53);
    EXPECT_FAIL(write_bytes("pb_range.ply", b.p, b.n), where, "out of range");
    b.n -= 4;
    put_uint(&b, (uint32_t)-5, 4, false);
    EXPECT_FAIL(write_bytes("pb_neg.ply", b.p, b.n), where, "index -5 out of range");
    /* truncated in the index list; truncated in the vertices (the size
     * check sees that before reading) */
    snprintf(where, sizeof where, "byte offset %zu:", h + 37); /* the list is too long */
    EXPECT_FAIL(write_bytes("pb_trunc.ply", b.p, h + 55), where, "unexpected end of file");
    EXPECT_FAIL(write_bytes("pb_trunc2.ply", b.p, h + 22), ":3:", "claims 3 records");
    /* non-finite coordinate at vertex 1, y */
    memcpy(b.p + h + 16, "\0\0\xc0\x7f", 4);
    snprintf(where, sizeof where, "byte offset %zu:", h + 16);
    EXPECT_FAIL(write_bytes("pb_nan.ply", b.p, b.n), where, "non-finite");
    /* list of 2 corners */
    memset(b.p + h + 16, 0, 4);
    b.p[h + 36] = 2;
    snprintf(where, sizeof where, "byte offset %zu:", h + 36);
    EXPECT_FAIL(write_bytes("pb_two.ply", b.p, b.n), where, "at least 3");
    b.p[h + 36] = 3;
    /* huge list count claims more than the file has */
    bytes c = {0};
    puts_(&c, "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\n"
              "property float y\nproperty float z\nproperty list uint float junk\nend_header\n");
    size_t hc = c.n;
    for (int i = 0; i < 3; i++)
        put_f32(&c, 1, true);
    put_uint(&c, 0xfffffff0u, 4, true);
    put_f32(&c, 1, true);
    snprintf(where, sizeof where, "byte offset %zu:", hc + 16);
    EXPECT_FAIL(write_bytes("pb_list.ply", c.p, c.n), where, "unexpected end of file");
    free(c.p);
    /* garbage right after the magic */
    bytes g = {0};
    puts_(&g, "ply\n");
    tu_rng r;
    tu_seed(&r, 7, 7);
    for (int i = 0; i < 300; i++) {
        unsigned char x = (unsigned char)(tu_next(&r) | 0x80);
        put(&g, &x, 1);
    }
    EXPECT_FAIL(write_bytes("pb_garbage.ply", g.p, g.n), ":2:", NULL);
    put(&g, "", 1);
    EXPECT_FAIL(write_bytes("pb_garbage_nul.ply", g.p, g.n), ":2:", NULL);
    free(g.p);
    /* a gzip PLY truncated mid-stream */
    bytes big = {0};
    puts_(&big, "ply\nformat binary_little_endian 1.0\nelement vertex 50000\nproperty float x\n"
                "property float y\nproperty float z\nend_header\n");
    for (int i = 0; i < 150000; i++)
        put_f32(&big, (float)(tu_next(&r) % 1000), false);
    const char *gz = write_gz("pbig.ply.gz", big.p, big.n);
    tool_mesh m;
    LOAD_OK(gz, &m);
    CHECK(m.vertex_count == 50000);
    mesh_free(&m);
    FILE *f = fopen(gz, "rb");
    static unsigned char zbuf[1 << 20];
    size_t zn = f ? fread(zbuf, 1, sizeof zbuf, f) : 0;
    if (f)
        fclose(f);
    EXPECT_FAIL(write_bytes("pbig_trunc.ply.gz", zbuf, zn / 2), "byte offset", "read error");
    free(big.p);
    free(b.p);
}

/* ------------------------------------------------------- robustness */

/* any input: no crash, and a successful load yields a consistent mesh */
static void load_anything(const char *name, const unsigned char *data, size_t n, bool gz)
{
    const char *p = gz ? write_gz(name, data, n) : write_bytes(name, data, n);
    tool_mesh m;
    char err[256];
    err[0] = 'x';
    if (load(p, &m, err, sizeof err)) {
        bool good = m.triangle_count == 0 || m.indices;
        for (size_t i = 0; i < 3 * m.triangle_count && good; i++)
            good = m.indices[i] < m.vertex_count;
        for (size_t i = 0; i < 3 * m.vertex_count && good; i++)
            good = isfinite(m.vertices[i]);
        CHECK_MSG(good, "%s: inconsistent mesh from a successful load", name);
        mesh_free(&m);
    } else {
        CHECK_MSG(strstr(err, p) != NULL, "%s: message '%s' lacks the file name", name, err);
    }
}

static void test_garbage(void)
{
    tu_rng r;
    tu_seed(&r, 20240601, 3);
    /* the fixtures the fuzzing starts from */
    bytes src[6] = {{0}};
    puts_(&src[0], obj_forms);
    puts_(&src[1], "v 1 2 3\r\nv -1 -2 -3 # x\nv 0.5 1e3 -7\nf 1/1/1 2//2 3/3 -1\nf -3 -2 -1\n");
    make_ply_ascii(&src[2]);
    make_ply_binary(&src[3], false, true, false);
    make_ply_binary(&src[4], true, false, true);
    make_ply_binary(&src[5], false, false, false);
    static const char alphabet[] = "vf0123456789 \n\r\t/-+.#eE";
    size_t iters = tu_scaled(300);
    for (int s = 0; s < 6; s++) {
        /* every truncation */
        for (size_t n = 0; n <= src[s].n; n++)
            load_anything("trunc.bin", src[s].p, n, false);
        /* random mutations */
        unsigned char *buf = malloc(src[s].n + 1);
        for (size_t it = 0; it < iters; it++) {
            memcpy(buf, src[s].p, src[s].n);
            int k = 1 + (int)(tu_next(&r) % 4);
            for (int j = 0; j < k; j++) {
                size_t at = tu_next(&r) % src[s].n;
                uint32_t how = tu_next(&r) % 3;
                buf[at] = how == 0   ? (unsigned char)tu_next(&r)
                          : how == 1 ? (unsigned char)alphabet[tu_next(&r) % (sizeof alphabet - 1)]
                                     : (unsigned char)(buf[at] ^ (1u << (tu_next(&r) % 8)));
            }
            load_anything("mut.bin", buf, src[s].n, (it & 15) == 0);
        }
        free(buf);
    }
    /* pure random bytes, random text from OBJ's alphabet, random PLY bodies */
    unsigned char buf[4096];
    for (size_t it = 0; it < iters; it++) {
        size_t n = tu_next(&r) % sizeof buf;
        int kind = (int)(it % 3);
        for (size_t i = 0; i < n; i++)
            buf[i] = kind == 0 ? (unsigned char)tu_next(&r)
                               : (unsigned char)alphabet[tu_next(&r) % (sizeof alphabet - 1)];
        if (kind == 2 && n > src[3].n / 2) /* a valid header, then noise */
            memcpy(buf, src[3].p, src[3].n / 2);
        load_anything("rand.bin", buf, n, it % 7 == 0);
    }
    for (int s = 0; s < 6; s++)
        free(src[s].p);
}

/* ------------------------------------------------------ shared scenes */

/* an independent, naive reading (strtof / strtol per token) */
static bool naive_obj(const char *path, tool_mesh *m)
{
    gzFile f = gzopen(path, "rb");
    if (!f)
        return false;
    size_t vcap = 0, tcap = 0;
    memset(m, 0, sizeof *m);
    char line[4096];
    while (gzgets(f, line, sizeof line)) {
        char *save = NULL, *tok = strtok_r(line, " \t\r\n", &save);
        if (!tok)
            continue;
        if (strcmp(tok, "v") == 0) {
            if (!mesh_grow((void **)&m->vertices, &vcap, m->vertex_count + 1, 12))
                abort();
            for (int k = 0; k < 3; k++)
                m->vertices[3 * m->vertex_count + k] = strtof(strtok_r(NULL, " \t\r\n", &save), NULL);
            m->vertex_count++;
        } else if (strcmp(tok, "f") == 0) {
            long c[64];
            int n = 0;
            while (n < 64 && (tok = strtok_r(NULL, " \t\r\n", &save)) != NULL)
                c[n++] = strtol(tok, NULL, 10) - 1;
            for (int j = 1; j + 1 < n; j++) {
                if (!mesh_grow((void **)&m->indices, &tcap, m->triangle_count + 1, 12))
                    abort();
                uint32_t *t = m->indices + 3 * m->triangle_count++;
                t[0] = (uint32_t)c[0], t[1] = (uint32_t)c[j], t[2] = (uint32_t)c[j + 1];
            }
        }
    }
    gzclose(f);
    return true;
}

static void test_shared(void)
{
    const char *dir = tu_shared_dir();
    if (!dir) {
        printf("test_loaders: ISECT_SHARED_DIR not found, shared scenes skipped\n");
        return;
    }
    static const struct {
        const char *name;
        size_t tris, verts;
        const char *lo[3], *hi[3];
        bool exact; /* README bounds are the file's own strings */
    } scenes[] = {
        {"bunny", 69451, 35947, {"-0.09469", "0.032987", "-0.061874"},
         {"0.061009", "0.187321", "0.0588"}, true},
        {"assimp_box_quads", 12, 8, {"-0.5", "-0.5", "-0.5"}, {"0.5", "0.5", "0.5"}, true},
        {"assimp_spider", 1368, 762, {"-92.65524", "-42.23383", "-106.6912"},
         {"57.93622", "37.50395", "86.6912"}, false},
        {"assimp_wuson", 3732, 2117, {"-0.459976", "-0.000566", "-1.622242"},
         {"0.459976", "1.515251", "1.622242"}, false},
        {"crytek_sponza", 262205, 165046, {"-192.095", "-12.6443", "-118.281"},
         {"179.991", "142.943", "110.543"}, false},
        {"dragon", 871414, 437645, {"-0.108324", "0.0527295", "-0.0504143"},
         {"0.0965662", "0.197173", "0.0412075"}, false},
    };
    for (size_t s = 0; s < sizeof scenes / sizeof scenes[0]; s++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/scenes/%s.obj.gz", dir, scenes[s].name);
        if (s > 0 && access(path, R_OK) != 0)
            continue; /* only the bunny is required */
        tool_mesh m;
        LOAD_OK(path, &m);
        CHECK_MSG(m.vertex_count == scenes[s].verts, "%s: %zu vertices", scenes[s].name,
                  m.vertex_count);
        CHECK_MSG(m.triangle_count == scenes[s].tris, "%s: %zu triangles", scenes[s].name,
                  m.triangle_count);
        float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (size_t i = 0; i < m.vertex_count; i++)
            for (int k = 0; k < 3; k++) {
                lo[k] = fminf(lo[k], m.vertices[3 * i + k]);
                hi[k] = fmaxf(hi[k], m.vertices[3 * i + k]);
            }
        for (int k = 0; k < 3; k++) {
            float l = strtof(scenes[s].lo[k], NULL), h = strtof(scenes[s].hi[k], NULL);
            if (scenes[s].exact) {
                CHECK_FEQ(lo[k], l);
                CHECK_FEQ(hi[k], h);
            } else { /* printed with 6-7 significant digits */
                CHECK_NEAR(lo[k], l, 1e-5 * fabs(l) + 1e-6);
                CHECK_NEAR(hi[k], h, 1e-5 * fabs(h) + 1e-6);
            }
        }
        if (s == 0) {
            /* not every bunny vertex is used (34,834 of 35,947, counted
             * independently), but the used ones span the same box */
            unsigned char *used = calloc(m.vertex_count + 1, 1);
            size_t nused = 0;
            float ulo[3] = {INFINITY, INFINITY, INFINITY}, uhi[3] = {-INFINITY, -INFINITY, -INFINITY};
            for (size_t i = 0; used && i < 3 * m.triangle_count; i++) {
                uint32_t v = m.indices[i];
                if (v < m.vertex_count && !used[v]) {
                    used[v] = 1;
                    nused++;
                    for (int k = 0; k < 3; k++) {
                        ulo[k] = fminf(ulo[k], m.vertices[3 * v + k]);
                        uhi[k] = fmaxf(uhi[k], m.vertices[3 * v + k]);
                    }
                }
            }
            CHECK(nused == 34834);
            for (int k = 0; k < 3; k++) {
                CHECK_FEQ(ulo[k], lo[k]);
                CHECK_FEQ(uhi[k], hi[k]);
            }
            free(used);
        }
        if (s < 2) { /* the bunny and the quads: bit for bit */
            tool_mesh n;
            CHECK(naive_obj(path, &n));
            CHECK_MSG(same_mesh(&m, &n), "%s differs from a naive strtof reading", path);
            mesh_free(&n);
        }
        mesh_free(&m);
    }
}

int main(void)
{
    /* thousands of small files: prefer memory (/dev/shm) to a busy disk */
    const char *bases[3] = {getenv("TMPDIR"), "/dev/shm", "/tmp"};
    bool made = false;
    for (int i = 0; i < 3 && !made; i++) {
        if (!bases[i] || access(bases[i], W_OK) != 0)
            continue;
        snprintf(tmpdir, sizeof tmpdir, "%s/isect_loaders_XXXXXX", bases[i]);
        made = mkdtemp(tmpdir) != NULL;
    }
    if (!made) {
        perror("mkdtemp");
        return 1;
    }
    test_obj_forms();
    test_obj_negative_and_forward();
    test_obj_polygons();
    test_obj_whitespace_comments();
    test_obj_rounding();
    test_obj_gzip();
    test_obj_large();
    test_obj_errors();
    test_ply_good();
    test_ply_errors();
    test_garbage();
    test_shared();
    if (tu_failures == 0) { /* keep the fixtures of a failed run for inspection */
        char cmd[400];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", tmpdir);
    } else {
        fprintf(stderr, "fixtures kept in %s\n", tmpdir);
    }
    return tu_finish("test_loaders");
}
