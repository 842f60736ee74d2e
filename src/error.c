/*
 * error.c — status names, the thread-local last-error message, and the
 * version functions.
 */
#include "internal.h"

#include <stdio.h>

static _Thread_local char last_error[512];

isect_status isect__fail(isect_status status, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(last_error, sizeof last_error, fmt, ap);
    va_end(ap);
    return status;
}

const char *isect_last_error(void) { return last_error; }

isect_status isect__validate_fail(char *msg, size_t size, const char *fmt, ...)
{
    if (msg && size) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(msg, size, fmt, ap);
        va_end(ap);
    }
    return ISECT_ERROR_INVALID_OPERATION;
}

const char *isect_status_string(isect_status status)
{
    switch (status) {
    case ISECT_OK: return "ISECT_OK";
    case ISECT_ERROR_INVALID_ARGUMENT: return "ISECT_ERROR_INVALID_ARGUMENT";
    case ISECT_ERROR_OUT_OF_MEMORY: return "ISECT_ERROR_OUT_OF_MEMORY";
    case ISECT_ERROR_OUT_OF_RANGE: return "ISECT_ERROR_OUT_OF_RANGE";
    case ISECT_ERROR_OVERFLOW: return "ISECT_ERROR_OVERFLOW";
    case ISECT_ERROR_INVALID_OPERATION: return "ISECT_ERROR_INVALID_OPERATION";
    case ISECT_ERROR_UNSUPPORTED: return "ISECT_ERROR_UNSUPPORTED";
    }
    return "ISECT_ERROR_UNKNOWN";
}

int isect_version(void) { return ISECT_VERSION; }

const char *isect_version_string(void) { return ISECT_VERSION_STRING; }
