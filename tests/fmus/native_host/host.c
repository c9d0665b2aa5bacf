/* A minimal non-Python FMI 2.0 Co-Simulation host (tests/fmus/test_native.py compiles and runs it).
 *
 *   host UNZIPDIR MODEL_IDENTIFIER GUID STEP NSTEPS [-r VR=VALUE]... [-i VR=VALUE]... VR...
 *
 * dlopens UNZIPDIR/binaries/linux64/MODEL_IDENTIFIER.so, instantiates it (resources at
 * file://UNZIPDIR/resources), applies the -r (fmi2SetReal) and -i (fmi2SetInteger) values
 * before initialization, then prints "time,<vr>..." and one CSV row (%.17g) after
 * initialization and after each of NSTEPS doSteps of STEP seconds. FMU log messages go to
 * stderr. Exit status 0 on success, 2 on a usage error, 3 on an FMU error.
 * The library is never dlclose'd: pythonfmu keeps interpreter state in it.
 */
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAXV 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%d] %s %s: ", (int)status, name ? name : "?", category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *sym(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "host: %s not found: %s\n", name, dlerror());
        exit(3);
    }
    return f;
}

#define CHECK(call)                                                                      \
    do {                                                                                 \
        fmi2Status st_ = (call);                                                         \
        if (st_ > fmi2Warning) {                                                         \
            fprintf(stderr, "host: %s returned status %d\n", #call, (int)st_);          \
            rc = 3;                                                                      \
            goto done;                                                                   \
        }                                                                                \
    } while (0)

int main(int argc, char **argv)
{
    char lib_path[PATH_MAX + 256], dir[PATH_MAX], uri[PATH_MAX + 32];
    fmi2ValueReference rvr[MAXV], ivr[MAXV], out[MAXV];
    fmi2Real rval[MAXV], y[MAXV];
    fmi2Integer ival[MAXV];
    size_t nr = 0, ni = 0, no = 0, j;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    double step, t = 0.0;
    long n, k;
    int a, rc = 0;

    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_IDENTIFIER GUID STEP NSTEPS "
                        "[-r VR=VALUE]... [-i VR=VALUE]... VR...\n", argv[0]);
        return 2;
    }
    if (!realpath(argv[1], dir)) {
        perror(argv[1]);
        return 2;
    }
    step = strtod(argv[4], NULL);
    n = strtol(argv[5], NULL, 10);
    for (a = 6; a < argc; a++) {
        if ((!strcmp(argv[a], "-r") || !strcmp(argv[a], "-i")) && a + 1 < argc) {
            char *eq = strchr(argv[a + 1], '=');
            if (!eq || nr >= MAXV || ni >= MAXV) return 2;
            if (argv[a][1] == 'r') {
                rvr[nr] = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
                rval[nr++] = strtod(eq + 1, NULL);
            } else {
                ivr[ni] = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
                ival[ni++] = (fmi2Integer)strtol(eq + 1, NULL, 10);
            }
            a++;
        } else if (no < MAXV) {
            out[no++] = (fmi2ValueReference)strtoul(argv[a], NULL, 10);
        }
    }

    snprintf(lib_path, sizeof lib_path, "%s/binaries/linux64/%s.so", dir, argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "host: %s\n", dlerror());
        return 3;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init =
        (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)sym(lib, "fmi2SetInteger");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");

    fmi2Component c = instantiate("host", fmi2CoSimulation, argv[3], uri, &cb, fmi2False,
                                  fmi2True);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        return 3;
    }
    CHECK(setup(c, fmi2False, 0.0, t, fmi2False, 0.0));
    if (nr) CHECK(set_real(c, rvr, nr, rval));
    if (ni) CHECK(set_integer(c, ivr, ni, ival));
    CHECK(enter(c));
    CHECK(exit_init(c));
    printf("time");
    for (j = 0; j < no; j++) printf(",%u", out[j]);
    printf("\n");
    for (k = 0; k <= n; k++) {
        if (k > 0) {
            CHECK(do_step(c, t, step, fmi2True));
            t = (double)k * step;
        }
        CHECK(get_real(c, out, no, y));
        printf("%.17g", t);
        for (j = 0; j < no; j++) printf(",%.17g", y[j]);
        printf("\n");
    }
    CHECK(terminate(c));
done:
    free_instance(c);
    fflush(stdout);
    return rc;
}
