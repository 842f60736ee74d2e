/*
 * png_write.h — write an 8-bit RGB PNG with libpng (sRGB chunk set).
 */
#ifndef ISECT_TOOL_PNG_WRITE_H
#define ISECT_TOOL_PNG_WRITE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* rgb: width*height*3 bytes, rows top to bottom.  false with a message in
 * err on failure (the file may then be partly written). */
bool png_write_rgb8(const char *path, const uint8_t *rgb, int width, int height, char *err,
                    size_t err_size);

#endif
