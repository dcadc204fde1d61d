/* Plain C host for the drillstring FMU (FMI 2.0 Co-Simulation API, no Python in the process).
 *
 *   host UNZIPPED_FMU_DIR STOP_TIME STEP [name=value ...]
 *
 * dlopens binaries/linux64/drillstring.so, reads the GUID and value references from
 * modelDescription.xml (a minimal scan of the attributes), sets the given parameters/inputs,
 * steps from 0 to STOP_TIME with t = n*STEP, and prints a table of the main outputs every
 * 1/100 of the run, then the wall time per doStep and the real-time factor on stderr.
 *
 * DS_HOST_GLOBAL=1 loads the library with RTLD_GLOBAL. DS_HOST_CONTROLLER=UNZIPPED_CONTROLLER_DIR
 * (implies RTLD_GLOBAL for both libraries, loaded into the one process) closes the loop with the
 * top-drive controller FMU: before every step the controller reads the drillstring's
 * omega_surface and torque_surface, its torque_motor goes to the drillstring (drive_mode 1),
 * and the name=value arguments prefixed "ctl." go to the controller (e.g. ctl.omega_set=8);
 * the table gets the column torque_motor.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    long n;
    char *buf;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END); n = ftell(f); fseek(f, 0, SEEK_SET);
    buf = (char *)malloc((size_t)n + 1);
    if (!buf) { fclose(f); return NULL; }
    if (fread(buf, 1, (size_t)n, f) != (size_t)n) { fclose(f); free(buf); return NULL; }
    buf[n] = 0;
    fclose(f);
    return buf;
}

/* attribute value after key=" in s, copied into out */
static int attr(const char *s, const char *key, char *out, size_t len) {
    char pat[64];
    const char *p, *q;
    snprintf(pat, sizeof pat, " %s=\"", key);
    p = strstr(s, pat);
    if (!p) return 0;
    p += strlen(pat);
    q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= len) return 0;
    memcpy(out, p, (size_t)(q - p));
    out[q - p] = 0;
    return 1;
}

/* value reference and type (R/I) of the variable called name */
static int find_var(const char *xml, const char *name, unsigned *vr, char *type) {
    char pat[160], buf[64];
    const char *p, *e;
    snprintf(pat, sizeof pat, "name=\"%s\"", name);
    p = strstr(xml, pat);
    if (!p) return 0;
    e = strstr(p, "</ScalarVariable>");
    if (!e || !attr(p - 1, "valueReference", buf, sizeof buf)) return 0;
    *vr = (unsigned)strtoul(buf, NULL, 10);
    *type = strstr(p, "<Integer") && strstr(p, "<Integer") < e ? 'I' : 'R';
    return 1;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s (%d): ", name, category, (int)status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD(f) f##TYPE *f = (f##TYPE *)dlsym(lib, #f); if (!f) { fprintf(stderr, "missing %s\n", #f); return 2; }

/* the controller FMU of DS_HOST_CONTROLLER: library, instance, value references */
typedef struct {
    void *lib;
    fmi2Component c;
    fmi2ValueReference vr_in[2], vr_tq;
    char *xml;
    fmi2DoStepTYPE *doStep;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
} Ctl;

static int ctl_open(Ctl *k, const char *dir, const fmi2CallbackFunctions *cb, double stop, int argc, char **argv) {
    char path[4096], guid[128], uri[4200];
    const char *ins[2] = {"omega_surface", "torque_surface"};
    fmi2InstantiateTYPE *inst;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exitinit;
    fmi2SetIntegerTYPE *setInt;
    char t;
    int i;
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    k->xml = read_file(path);
    if (!k->xml || !attr(k->xml, "guid", guid, sizeof guid)) { fprintf(stderr, "cannot read %s\n", path); return 2; }
    snprintf(path, sizeof path, "%s/binaries/linux64/topdrive_controller.so", dir);
    k->lib = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    if (!k->lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    inst = (fmi2InstantiateTYPE *)dlsym(k->lib, "fmi2Instantiate");
    setup = (fmi2SetupExperimentTYPE *)dlsym(k->lib, "fmi2SetupExperiment");
    enter = (fmi2EnterInitializationModeTYPE *)dlsym(k->lib, "fmi2EnterInitializationMode");
    exitinit = (fmi2ExitInitializationModeTYPE *)dlsym(k->lib, "fmi2ExitInitializationMode");
    setInt = (fmi2SetIntegerTYPE *)dlsym(k->lib, "fmi2SetInteger");
    k->doStep = (fmi2DoStepTYPE *)dlsym(k->lib, "fmi2DoStep");
    k->getReal = (fmi2GetRealTYPE *)dlsym(k->lib, "fmi2GetReal");
    k->setReal = (fmi2SetRealTYPE *)dlsym(k->lib, "fmi2SetReal");
    if (!inst || !setup || !enter || !exitinit || !setInt || !k->doStep || !k->getReal || !k->setReal) {
        fprintf(stderr, "controller: missing FMI functions\n");
        return 2;
    }
    for (i = 0; i < 2; i++)
        if (!find_var(k->xml, ins[i], &k->vr_in[i], &t)) { fprintf(stderr, "controller: no variable %s\n", ins[i]); return 2; }
    if (!find_var(k->xml, "torque_motor", &k->vr_tq, &t)) { fprintf(stderr, "controller: no torque_motor\n"); return 2; }
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    k->c = inst("controller", fmi2CoSimulation, guid, uri, cb, fmi2False, fmi2False);
    if (!k->c) { fprintf(stderr, "controller: fmi2Instantiate failed\n"); return 3; }
    if (setup(k->c, fmi2False, 0.0, 0.0, fmi2True, stop) != fmi2OK || enter(k->c) != fmi2OK) return 3;
    for (i = 4; i < argc; i++) {
        char name[128], *eq = strchr(argv[i], '=');
        unsigned vr;
        if (strncmp(argv[i], "ctl.", 4) != 0) continue;
        if (!eq || (size_t)(eq - argv[i] - 4) >= sizeof name) { fprintf(stderr, "bad argument %s\n", argv[i]); return 2; }
        memcpy(name, argv[i] + 4, (size_t)(eq - argv[i] - 4));
        name[eq - argv[i] - 4] = 0;
        if (!find_var(k->xml, name, &vr, &t)) { fprintf(stderr, "controller: no variable %s\n", name); return 2; }
        if (t == 'I') { fmi2Integer v = atoi(eq + 1); if (setInt(k->c, &vr, 1, &v) != fmi2OK) return 3; }
        else { fmi2Real v = atof(eq + 1); if (k->setReal(k->c, &vr, 1, &v) != fmi2OK) return 3; }
    }
    return exitinit(k->c) == fmi2OK ? 0 : 3;
}

int main(int argc, char **argv) {
    char path[4096], guid[128], uri[4200];
    const char *outs[] = {"omega_bit", "omega_surface", "torque_surface", "tob", "wob", "hook_load", "bit_lateral",
                          "contact_force_max", "ssi"};
    enum { NOUT = sizeof outs / sizeof outs[0] };
    fmi2ValueReference vr_out[NOUT];
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    double stop, h, vals[NOUT];
    long n_steps, k, every;
    char *xml;
    void *lib;
    fmi2Component c;
    struct timespec t0, t1;
    int i, rep, repeat, status = 0;
    const char *rep_env = getenv("DS_HOST_REPEAT"); /* instantiate/run/free cycles (leak checks) */
    const char *ctl_dir = getenv("DS_HOST_CONTROLLER");
    const char *glob = getenv("DS_HOST_GLOBAL");
    Ctl ctl;
    fmi2ValueReference vr_ds_in[2], vr_ds_tq = 0;
    memset(&ctl, 0, sizeof ctl);
    repeat = rep_env ? atoi(rep_env) : 1;
    if (repeat < 1) repeat = 1;
    if (argc < 4) { fprintf(stderr, "usage: host FMU_DIR STOP_TIME STEP [name=value ...]\n"); return 2; }
    stop = atof(argv[2]);
    h = atof(argv[3]);
    if (!(h > 0) || !(stop > 0)) { fprintf(stderr, "STOP_TIME and STEP must be > 0\n"); return 2; }
    snprintf(path, sizeof path, "%s/modelDescription.xml", argv[1]);
    xml = read_file(path);
    if (!xml || !attr(xml, "guid", guid, sizeof guid)) { fprintf(stderr, "cannot read %s\n", path); return 2; }
    snprintf(path, sizeof path, "%s/binaries/linux64/drillstring.so", argv[1]);
    lib = dlopen(path, RTLD_NOW | ((ctl_dir || (glob && glob[0] == '1')) ? RTLD_GLOBAL : RTLD_LOCAL));
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    {
        LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal) LOAD(fmi2SetInteger)
        LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
        for (i = 0; i < NOUT; i++) {
            char t;
            if (!find_var(xml, outs[i], &vr_out[i], &t)) { fprintf(stderr, "no variable %s\n", outs[i]); return 2; }
        }
        if (ctl_dir) {
            char t;
            if (!find_var(xml, "omega_surface", &vr_ds_in[0], &t) || !find_var(xml, "torque_surface", &vr_ds_in[1], &t) ||
                !find_var(xml, "torque_motor", &vr_ds_tq, &t)) { fprintf(stderr, "no drillstring I/O\n"); return 2; }
            repeat = 1;
        }
        snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
        for (rep = 0; rep < repeat && status == 0; rep++) {
        c = fmi2Instantiate("host", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, stop) != fmi2OK) return 3;
        if (fmi2EnterInitializationMode(c) != fmi2OK) return 3;
        for (i = 4; i < argc; i++) {
            char name[128], *eq = strchr(argv[i], '=');
            unsigned vr;
            char t;
            if (strncmp(argv[i], "ctl.", 4) == 0) continue;
            if (!eq || (size_t)(eq - argv[i]) >= sizeof name) { fprintf(stderr, "bad argument %s\n", argv[i]); return 2; }
            memcpy(name, argv[i], (size_t)(eq - argv[i]));
            name[eq - argv[i]] = 0;
            if (!find_var(xml, name, &vr, &t)) { fprintf(stderr, "no variable %s\n", name); return 2; }
            if (t == 'I') { fmi2Integer v = atoi(eq + 1); if (fmi2SetInteger(c, &vr, 1, &v) != fmi2OK) return 3; }
            else { fmi2Real v = atof(eq + 1); if (fmi2SetReal(c, &vr, 1, &v) != fmi2OK) return 3; }
        }
        if (fmi2ExitInitializationMode(c) != fmi2OK) return 3;
        if (ctl_dir) { int r = ctl_open(&ctl, ctl_dir, &cb, stop, argc, argv); if (r) return r; }
        printf("time");
        for (i = 0; i < NOUT; i++) printf(" %s", outs[i]);
        printf(ctl_dir ? " torque_motor\n" : "\n");
        n_steps = (long)floor(stop / h + 0.5);
        every = n_steps / 100 > 0 ? n_steps / 100 : 1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < n_steps; k++) {
            double t = k * h, io[2], tq = 0.0; /* t = n h, never t += h */
            if (ctl_dir) { /* controller reads the string, its command drives the string; both step */
                if (fmi2GetReal(c, vr_ds_in, 2, io) != fmi2OK || ctl.setReal(ctl.c, ctl.vr_in, 2, io) != fmi2OK ||
                    ctl.getReal(ctl.c, &ctl.vr_tq, 1, &tq) != fmi2OK || fmi2SetReal(c, &vr_ds_tq, 1, &tq) != fmi2OK ||
                    ctl.doStep(ctl.c, t, h, fmi2True) != fmi2OK) { fprintf(stderr, "controller failed at t = %g\n", t); status = 4; break; }
            }
            if (fmi2DoStep(c, t, h, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed at t = %g\n", t); status = 4; break; }
            if ((k + 1) % every == 0 || k + 1 == n_steps) {
                if (fmi2GetReal(c, vr_out, NOUT, vals) != fmi2OK) { status = 4; break; }
                printf("%.6f", (k + 1) * h);
                for (i = 0; i < NOUT; i++) printf(" %.9g", vals[i]);
                if (ctl_dir) printf(" %.9g", tq);
                printf("\n");
            }
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        {
            double wall = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
            fprintf(stderr, "steps %ld wall %.6f s per_step %.3e s realtime_factor %.2f\n", k, wall, wall / (k > 0 ? k : 1),
                    (k * h) / (wall > 0 ? wall : 1e-12));
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
        }
    }
    if (ctl_dir && ctl.lib) {
        fmi2FreeInstanceTYPE *fr = (fmi2FreeInstanceTYPE *)dlsym(ctl.lib, "fmi2FreeInstance");
        if (fr && ctl.c) fr(ctl.c);
        dlclose(ctl.lib);
        free(ctl.xml);
    }
    dlclose(lib);
    free(xml);
    return status;
}
