/* Logging and the life-cycle mode and time accessors of a model core (C99; model_core.h), shared by
 * the drillstring cores (through ds_core_common.h) and the top-drive controller core
 * (controller/controller_model.c).
 *
 * Included by a core right after its struct DSInstance, which has the fields name, log, log_env,
 * logging_on and a state block S holding the life-cycle mode at S[0] and the time at S[1]. Needs
 * <stdarg.h> and <stdio.h>. */
#ifndef DS_LOG_H
#define DS_LOG_H

/* ------------------------------------------------------------------ logging */
void ds_log(DSInstance *d, int status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!d || !d->log) return;
    if (!d->logging_on && status == DS_OK) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    d->log(d->log_env, d->name, status, category, buf);
}

void ds_set_logging(DSInstance *d, int on) { d->logging_on = on; }
int ds_mode(const DSInstance *d) { return (int)d->S[0]; }
void ds_set_mode(DSInstance *d, int mode) { d->S[0] = (double)mode; }
double ds_time(const DSInstance *d) { return d->S[1]; }

#endif
