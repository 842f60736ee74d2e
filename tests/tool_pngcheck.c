/*
 * tool_pngcheck — `tool_pngcheck FILE W H`: exit 0 when FILE is a W x H
 * 8-bit RGB PNG whose pixels are not all one colour (and whose pixels show
 * at least 4 distinct values), 1 otherwise with a message.  Used by the
 * `isect render` tests (tests/test_tool.cmake).
 */
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: tool_pngcheck FILE W H\n");
        return 2;
    }
    const unsigned want_w = (unsigned)atoi(argv[2]), want_h = (unsigned)atoi(argv[3]);
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, argv[1])) {
        fprintf(stderr, "%s: not a readable PNG: %s\n", argv[1], img.message);
        return 1;
    }
    if (img.width != want_w || img.height != want_h) {
        fprintf(stderr, "%s: %ux%u, expected %ux%u\n", argv[1], img.width, img.height, want_w,
                want_h);
        png_image_free(&img);
        return 1;
    }
    if (img.format != PNG_FORMAT_RGB) {
        fprintf(stderr, "%s: not 8-bit RGB (format %u)\n", argv[1], img.format);
        png_image_free(&img);
        return 1;
    }
    size_t n = (size_t)img.width * img.height * 3;
    unsigned char *px = malloc(n);
    if (!px || !png_image_finish_read(&img, NULL, px, 0, NULL)) {
        fprintf(stderr, "%s: cannot decode: %s\n", argv[1], img.message);
        free(px);
        return 1;
    }
    unsigned char seen[256] = {0};
    int distinct = 0, differs = 0;
    for (size_t i = 0; i < n; i++) {
        if (!seen[px[i]]) {
            seen[px[i]] = 1;
            distinct++;
        }
        if (px[i] != px[i % 3])
            differs = 1;
    }
    free(px);
    if (!differs || distinct < 4) {
        fprintf(stderr, "%s: a flat image (%d distinct channel values)\n", argv[1], distinct);
        return 1;
    }
    printf("%s: %ux%u RGB, %d distinct channel values\n", argv[1], want_w, want_h, distinct);
    return 0;
}
