#include "uri.h"

#include <stdlib.h>
#include <string.h>

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

char *cs_dir_path(const char *path) {
    size_t n = strlen(path);
    char *out = malloc(n + 2);
    if (!out) return NULL;
    memcpy(out, path, n + 1);
    if (n == 0 || out[n - 1] != '/') out[n] = '/', out[n + 1] = '\0';
    return out;
}

char *cs_uri_to_path(const char *uri) {
    if (strncmp(uri, "file:", 5) != 0) return NULL;
    const char *p = uri + 5;
    if (strncmp(p, "///", 3) == 0) p += 2;                   /* file:///path */
    else if (strncmp(p, "//localhost/", 12) == 0) p += 11;   /* file://localhost/path */
    else if (strncmp(p, "//", 2) == 0) return NULL;          /* a remote host */
    size_t n = strlen(p);
    char *decoded = malloc(n + 1);
    if (!decoded) return NULL;
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        int hi, lo;
        if (p[i] == '%' && i + 2 < n && (hi = hex_value(p[i + 1])) >= 0 && (lo = hex_value(p[i + 2])) >= 0) {
            decoded[k++] = (char)(hi * 16 + lo);
            i += 2;
        } else {
            decoded[k++] = p[i];
        }
    }
    decoded[k] = '\0';
    char *out = cs_dir_path(decoded);
    free(decoded);
    return out;
}
