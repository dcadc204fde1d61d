/* FMU state of a drillstring model core (C99), shared by the reduced core (drillstring_model.c)
 * and the full-order core (full_model.c): a state is a copy of the instance's one block of doubles
 * S[0..L) (docs/fmu.md), tagged with the core's magic and model size; serialised as
 * u32 magic, u32 n, u64 L, L doubles, u64 FNV-1a of the preceding bytes.
 *
 * Included at the end of a core, after its DSInstance (fields S, L, M.n), with
 * DS_CORE_STATE_MAGIC defined and a function `static void ds_core_restored(DSInstance *d)` that
 * rebuilds what the core derives from S after a restore (nothing, or e.g. pivots held as doubles).
 * Needs ds_resources.h (ds_fnv1a). */
#ifndef DS_STATE_H
#define DS_STATE_H

/* serialised: u32 magic, u32 n, u64 L, L doubles, u64 fnv1a */
typedef struct { uint32_t magic; uint32_t n; uint64_t L; double *S; } DSState;

size_t ds_state_size(const DSInstance *d) { return 16 + 8 * d->L + 8; }

void *ds_state_alloc_copy(const DSInstance *d) {
    DSState *s = (DSState *)malloc(sizeof(DSState));
    if (!s) return NULL;
    s->S = (double *)malloc(sizeof(double) * d->L);
    if (!s->S) { free(s); return NULL; }
    s->magic = DS_CORE_STATE_MAGIC; s->n = (uint32_t)d->M.n; s->L = d->L;
    memcpy(s->S, d->S, sizeof(double) * d->L);
    return s;
}

void ds_state_update(const DSInstance *d, void *state) {
    DSState *s = (DSState *)state;
    memcpy(s->S, d->S, sizeof(double) * d->L);
}

int ds_state_restore(DSInstance *d, const void *state) {
    const DSState *s = (const DSState *)state;
    if (!s || s->magic != DS_CORE_STATE_MAGIC || s->L != d->L || s->n != (uint32_t)d->M.n) {
        ds_log(d, DS_ERROR, "logStatusError", "FMU state does not belong to this model");
        return DS_ERROR;
    }
    memcpy(d->S, s->S, sizeof(double) * d->L);
    ds_core_restored(d);
    return DS_OK;
}

void ds_state_free(void *state) {
    DSState *s = (DSState *)state;
    if (!s) return;
    free(s->S);
    free(s);
}

int ds_state_serialize(const DSInstance *d, const void *state, unsigned char *buf, size_t size) {
    const DSState *s = (const DSState *)state;
    uint64_t h;
    if (!s || size != ds_state_size(d) || s->L != d->L) return DS_ERROR;
    memcpy(buf, &s->magic, 4); memcpy(buf + 4, &s->n, 4); memcpy(buf + 8, &s->L, 8);
    memcpy(buf + 16, s->S, 8 * s->L);
    h = ds_fnv1a(buf, 16 + 8 * s->L);
    memcpy(buf + 16 + 8 * s->L, &h, 8);
    return DS_OK;
}

void *ds_state_deserialize(DSInstance *d, const unsigned char *buf, size_t size) {
    DSState *s;
    uint32_t magic, n;
    uint64_t L, h;
    if (!buf || size < 24) { ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state too short (%lu bytes)", (unsigned long)size); return NULL; }
    memcpy(&magic, buf, 4); memcpy(&n, buf + 4, 4); memcpy(&L, buf + 8, 8);
    if (magic != DS_CORE_STATE_MAGIC || L != d->L || n != (uint32_t)d->M.n || size != ds_state_size(d)) {
        ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state does not belong to this model");
        return NULL;
    }
    memcpy(&h, buf + 16 + 8 * L, 8);
    if (ds_fnv1a(buf, 16 + 8 * L) != h) { ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state: checksum mismatch"); return NULL; }
    s = (DSState *)malloc(sizeof(DSState));
    if (!s) return NULL;
    s->S = (double *)malloc(sizeof(double) * L);
    if (!s->S) { free(s); return NULL; }
    s->magic = magic; s->n = n; s->L = L;
    memcpy(s->S, buf + 16, 8 * L);
    return s;
}

#endif
