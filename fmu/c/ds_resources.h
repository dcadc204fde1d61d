/* Reading resources/drillstring.bin, shared by the drillstring model cores (C99): the reduced core
 * (drillstring_model.c, magic "DSFMUBIN") and the full-order core (full_model.c, "DSFULBIN") write
 * the same envelope around their data (fmu/reduced.py, fmu/full.py):
 *
 *     char[8] magic, uint32 format version, uint32 n_int, uint64 n_dbl,
 *     int32 ints[n_int], float64 dbls[n_dbl], uint64 checksum of all preceding bytes
 *
 * ds_read_resources opens, checks (size, magic, version, header, length, checksum) and unpacks it;
 * every refusal is logged with the file and the reason, and nothing is kept. Include after
 * model_core.h. */
#ifndef DS_RESOURCES_H
#define DS_RESOURCES_H

#include <stdlib.h>
#include <string.h>

/* FNV-1a 64 over the bytes of p */
static uint64_t ds_fnv1a(const unsigned char *p, size_t n) {
    uint64_t h = 1469598103934665603ull;
    size_t i;
    for (i = 0; i < n; i++) { h ^= p[i]; h *= 1099511628211ull; }
    return h;
}

/* resources directory (a native path) -> path of drillstring.bin (malloc'ed) */
static char *ds_resource_file(const char *dir) {
    size_t k;
    char *out;
    if (!dir) return NULL;
    k = strlen(dir);
    out = (char *)malloc(k + 32);
    if (!out) return NULL;
    memcpy(out, dir, k);
    while (k > 1 && (out[k - 1] == '/' || out[k - 1] == '\\')) k--;
    memcpy(out + k, "/drillstring.bin", 17);
    return out;
}

/* The data of one resource file: ints and dbls malloc'ed (the caller owns them), path for the
   caller's own messages (malloc'ed), id the stored checksum (the resources' identity). */
typedef struct {
    char *path;
    int *ints;
    double *dbls;
    uint32_t n_int;
    uint64_t n_dbl;
    uint64_t id;
} DSResources;

/* Read and check the resource file of resources directory loc. what names the data in the
   bad-magic message; n_int_min / n_dbl_max bound the header; checksum is the core's checksum
   of the bytes before the stored one. Returns DS_OK (r filled), DS_ERROR (logged, r empty) or
   DS_FATAL (out of memory). */
static int ds_read_resources(DSInstance *d, const char *loc, const char *magic, const char *what,
                             uint32_t format_version, uint32_t n_int_min, uint64_t n_dbl_max,
                             uint64_t (*checksum)(const unsigned char *, size_t), DSResources *r) {
    char *path = ds_resource_file(loc);
    FILE *fp;
    long fsize;
    unsigned char *buf = NULL;
    uint32_t version, n_int, i;
    uint64_t n_dbl, stored;
    size_t pos, need;
    memset(r, 0, sizeof(*r));
    if (!path) { ds_log(d, DS_ERROR, "logStatusError", "no resource location given"); return DS_ERROR; }
    fp = fopen(path, "rb");
    if (!fp) {
        ds_log(d, DS_ERROR, "logStatusError", "cannot open resource file %s", path);
        free(path);
        return DS_ERROR;
    }
    fseek(fp, 0, SEEK_END);
    fsize = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    if (fsize < 8 + 4 + 4 + 8 + 8) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s truncated (%ld bytes)", path, fsize);
        fclose(fp); free(path); return DS_ERROR;
    }
    buf = (unsigned char *)malloc((size_t)fsize);
    if (!buf || fread(buf, 1, (size_t)fsize, fp) != (size_t)fsize) {
        ds_log(d, DS_ERROR, "logStatusError", "cannot read resource file %s", path);
        fclose(fp); free(buf); free(path); return DS_ERROR;
    }
    fclose(fp);
    if (memcmp(buf, magic, 8) != 0) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: bad magic (not a %s)", path, what);
        free(buf); free(path); return DS_ERROR;
    }
    memcpy(&version, buf + 8, 4);
    memcpy(&n_int, buf + 12, 4);
    memcpy(&n_dbl, buf + 16, 8);
    if (version != format_version) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: format version %u, expected %u", path,
               (unsigned)version, (unsigned)format_version);
        free(buf); free(path); return DS_ERROR;
    }
    if (n_int < n_int_min || n_int > 100000000u || n_dbl > n_dbl_max) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: corrupt header", path);
        free(buf); free(path); return DS_ERROR;
    }
    need = 24 + 4 * (size_t)n_int + 8 * (size_t)n_dbl + 8;
    if ((size_t)fsize != need) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: size %ld bytes, header announces %lu (truncated or corrupt)",
               path, fsize, (unsigned long)need);
        free(buf); free(path); return DS_ERROR;
    }
    memcpy(&stored, buf + need - 8, 8);
    if (checksum(buf, need - 8) != stored) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: checksum mismatch (corrupt)", path);
        free(buf); free(path); return DS_ERROR;
    }
    r->ints = (int *)malloc(sizeof(int) * n_int);
    r->dbls = (double *)malloc(sizeof(double) * (size_t)(n_dbl ? n_dbl : 1));
    if (!r->ints || !r->dbls) { free(r->ints); free(r->dbls); free(buf); free(path); memset(r, 0, sizeof(*r)); return DS_FATAL; }
    pos = 24;
    for (i = 0; i < n_int; i++) { int32_t v; memcpy(&v, buf + pos, 4); r->ints[i] = v; pos += 4; }
    memcpy(r->dbls, buf + pos, 8 * (size_t)n_dbl);
    free(buf);
    r->path = path;
    r->n_int = n_int;
    r->n_dbl = n_dbl;
    r->id = stored;
    return DS_OK;
}

/* DS_OK when each of the nout output node indices idx is a candidate (0 <= idx < nc); else logged, DS_ERROR */
static int ds_check_out_idx(DSInstance *d, const int *idx, int nout, int nc) {
    int i;
    for (i = 0; i < nout; i++)
        if (idx[i] < 0 || idx[i] >= nc) {
            ds_log(d, DS_ERROR, "logStatusError", "resources: output node index %d out of range", idx[i]);
            return DS_ERROR;
        }
    return DS_OK;
}

/* DS_OK when the n doubles v are finite; else the first that is not is logged, DS_ERROR */
static int ds_check_finite(DSInstance *d, const double *v, uint64_t n) {
    uint64_t i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) {
            ds_log(d, DS_ERROR, "logStatusError", "resources: non-finite value at double %d", (int)i);
            return DS_ERROR;
        }
    return DS_OK;
}

#endif
