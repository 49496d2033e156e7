/* Resource locations: FMI 2.0 passes a file URI, FMI 3.0 a plain path. */
#ifndef COSOT_URI_H
#define COSOT_URI_H

/* A malloc'ed plain path ending in '/' from a "file:" URI (percent-decoded,
 * with or without an authority), or NULL if the URI is not a local file. */
char *cs_uri_to_path(const char *uri);

/* A malloc'ed copy of a plain path that ends in '/'. */
char *cs_dir_path(const char *path);

#endif
