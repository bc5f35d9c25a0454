/*
 * A minimal FMI 2.0 co-simulation host in C, to show that CMMGBladder.fmu runs outside a
 * Python host and to find out what environment it needs there (docs/c_host.md).
 *
 * It loads binaries/linux64/<modelIdentifier>.so of an unzipped FMU, instantiates it, sets
 * Real values in initialization mode, takes N_STEPS doSteps of STEP seconds from t = 0 and
 * prints the requested variables, one "name=value" line each (%.17g), then "status=ok".
 * Messages the FMU logs go to stderr as "fmu-log <status> <category>: <message>".
 * The caller (tests/test_c_host.py) reads value references from modelDescription.xml, so this
 * program needs no XML parser.
 *
 *   cmmg_c_host [--free-after-finalize] FMU_DIR MODEL_IDENTIFIER GUID STEP N_STEPS [ARG...]
 *     --free-after-finalize  then Py_FinalizeEx, one more fmi2DoStep (its status printed) and
 *          fmi2FreeInstance from atexit, as OMSimulator frees FMUs after Python has ended
 *     ARG  s:VR:VALUE   set Real VR to VALUE before exitInitializationMode
 *          r:VR:NAME    print Real VR as NAME after the last step
 *          i:VR:NAME    print Integer VR as NAME after the last step
 *
 * Exit status: 0 ok, 1 usage, 2 binary not loadable, 3 instantiation failed, 4 an FMI call
 * returned fmi2Error or worse (the function is named on stderr), 5 no Python to finalize.
 *
 * Build: cc -std=c99 -Wall -Wextra -O2 -o cmmg_c_host cmmg_c_host.c -ldl
 */

#define _XOPEN_SOURCE 700 /* realpath under -std=c99 */

#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- The part of the FMI 2.0 C API this host uses (ABI of fmi2FunctionTypes.h) --------- */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
#define fmi2True 1
#define fmi2False 0
typedef const char *fmi2String;

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String,
                   ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef struct {
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*Terminate)(fmi2Component);
    void (*FreeInstance)(fmi2Component);
} Api;

static const char *const STATUS_NAMES[] = {"OK", "Warning", "Discard", "Error", "Fatal",
                                           "Pending"};

static const char *status_name(fmi2Status status)
{
    return (unsigned)status <= fmi2Pending ? STATUS_NAMES[status] : "?";
}

/* The FMI logger's message is a printf format with its arguments following. */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)instance;
    fprintf(stderr, "fmu-log %s %s: ", status_name(status), category ? category : "");
    va_list args;
    va_start(args, message);
    vfprintf(stderr, message ? message : "", args);
    va_end(args);
    fputc('\n', stderr);
}

static int resolve(void *library, const char *name, void *target)
{
    void *symbol = dlsym(library, name);
    if (symbol == NULL) {
        fprintf(stderr, "cmmg_c_host: %s not found in the FMU binary\n", name);
        return 0;
    }
    /* POSIX: object and function pointers have the same representation. */
    memcpy(target, &symbol, sizeof symbol);
    return 1;
}

static int load(const char *binary, Api *api)
{
    /* RTLD_LOCAL: the FMU's symbols stay private to it, as in any FMI host. */
    void *library = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "cmmg_c_host: cannot load %s: %s\n", binary, dlerror());
        return 0;
    }
    return resolve(library, "fmi2Instantiate", &api->Instantiate) &&
           resolve(library, "fmi2SetupExperiment", &api->SetupExperiment) &&
           resolve(library, "fmi2EnterInitializationMode", &api->EnterInitializationMode) &&
           resolve(library, "fmi2ExitInitializationMode", &api->ExitInitializationMode) &&
           resolve(library, "fmi2SetReal", &api->SetReal) &&
           resolve(library, "fmi2GetReal", &api->GetReal) &&
           resolve(library, "fmi2GetInteger", &api->GetInteger) &&
           resolve(library, "fmi2DoStep", &api->DoStep) &&
           resolve(library, "fmi2Terminate", &api->Terminate) &&
           resolve(library, "fmi2FreeInstance", &api->FreeInstance);
}

static int ok(fmi2Status status, const char *function)
{
    if (status >= fmi2Error) {
        fprintf(stderr, "cmmg_c_host: %s returned fmi2%s\n", function, status_name(status));
        return 0;
    }
    return 1;
}

/* "k:VR:REST" -> kind k, value reference VR and a pointer to REST; 0 if malformed. */
static int parse_arg(const char *arg, char *kind, fmi2ValueReference *vr, const char **rest)
{
    char *end = NULL;
    if (strlen(arg) < 5 || arg[1] != ':') {
        return 0;
    }
    unsigned long value = strtoul(arg + 2, &end, 10);
    if (end == arg + 2 || *end != ':' || end[1] == '\0' || value > 0xffffffffUL) {
        return 0;
    }
    *kind = arg[0];
    *vr = (fmi2ValueReference)value;
    *rest = end + 1;
    return 1;
}

static int set_values(const Api *api, fmi2Component c, int argc, char **argv)
{
    for (int i = 0; i < argc; ++i) {
        char kind = 0;
        fmi2ValueReference vr = 0;
        const char *rest = NULL;
        parse_arg(argv[i], &kind, &vr, &rest);
        if (kind != 's') {
            continue;
        }
        char *end = NULL;
        fmi2Real value = strtod(rest, &end);
        if (*end != '\0') {
            fprintf(stderr, "cmmg_c_host: not a number in %s\n", argv[i]);
            return 0;
        }
        if (!ok(api->SetReal(c, &vr, 1, &value), "fmi2SetReal")) {
            return 0;
        }
    }
    return 1;
}

static int print_values(const Api *api, fmi2Component c, int argc, char **argv)
{
    for (int i = 0; i < argc; ++i) {
        char kind = 0;
        fmi2ValueReference vr = 0;
        const char *name = NULL;
        parse_arg(argv[i], &kind, &vr, &name);
        if (kind == 'r') {
            fmi2Real value = 0.0;
            if (!ok(api->GetReal(c, &vr, 1, &value), "fmi2GetReal")) {
                return 0;
            }
            printf("%s=%.17g\n", name, value);
        } else if (kind == 'i') {
            fmi2Integer value = 0;
            if (!ok(api->GetInteger(c, &vr, 1, &value), "fmi2GetInteger")) {
                return 0;
            }
            printf("%s=%d\n", name, value);
        }
    }
    return 1;
}

static int simulate(const Api *api, fmi2Component c, double step, long n, int argc, char **argv)
{
    if (!ok(api->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
            "fmi2SetupExperiment") ||
        !ok(api->EnterInitializationMode(c), "fmi2EnterInitializationMode") ||
        !set_values(api, c, argc, argv) ||
        !ok(api->ExitInitializationMode(c), "fmi2ExitInitializationMode")) {
        return 0;
    }
    for (long k = 0; k < n; ++k) {
        /* k * step, not a running sum, so that no round-off accumulates in the time. */
        if (!ok(api->DoStep(c, (double)k * step, step, fmi2True), "fmi2DoStep")) {
            return 0;
        }
    }
    return print_values(api, c, argc, argv) && ok(api->Terminate(c), "fmi2Terminate");
}

static struct { Api api; fmi2Component c; } at_exit; /* what free_at_exit frees */
static void free_at_exit(void) { at_exit.api.FreeInstance(at_exit.c); }

/* Py_FinalizeEx of the FMU's interpreter, after taking the GIL the FMU released. */
static int finalize_python(void)
{
    int (*ensure)(void) = NULL, (*finalize)(void) = NULL;
    if (!resolve(RTLD_DEFAULT, "PyGILState_Ensure", &ensure) ||
        !resolve(RTLD_DEFAULT, "Py_FinalizeEx", &finalize)) {
        return 0;
    }
    ensure();
    return finalize() == 0;
}

static int usage(void)
{
    fprintf(stderr, "usage: cmmg_c_host FMU_DIR MODEL_IDENTIFIER GUID STEP N_STEPS "
                    "[s:VR:VALUE | r:VR:NAME | i:VR:NAME]...\n");
    return 1;
}

int main(int argc, char **argv)
{
    int free_after_finalize = argc > 1 && strcmp(argv[1], "--free-after-finalize") == 0;
    argc -= free_after_finalize;
    argv += free_after_finalize;
    if (argc < 6) {
        return usage();
    }
    const char *identifier = argv[2];
    const char *guid = argv[3];
    char *end = NULL;
    double step = strtod(argv[4], &end);
    long n = strtol(argv[5], &end, 10);
    for (int i = 6; i < argc; ++i) {
        char kind = 0;
        fmi2ValueReference vr = 0;
        const char *rest = NULL;
        if (!parse_arg(argv[i], &kind, &vr, &rest) || strchr("sri", kind) == NULL) {
            fprintf(stderr, "cmmg_c_host: bad argument %s\n", argv[i]);
            return usage();
        }
    }
    char root[PATH_MAX];
    if (!(step > 0.0) || n < 0 || realpath(argv[1], root) == NULL) {
        return usage();
    }
    char binary[PATH_MAX + 300];
    char resources[PATH_MAX + 20];
    snprintf(binary, sizeof binary, "%s/binaries/linux64/%s.so", root, identifier);
    /* pythonfmu strips "file://" and uses the rest as a path, so it is not percent-encoded. */
    snprintf(resources, sizeof resources, "file://%s/resources", root);

    Api api;
    if (!load(binary, &api)) {
        return 2;
    }
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c =
        api.Instantiate("c_host", fmi2CoSimulation, guid, resources, &callbacks, fmi2False,
                        fmi2False);
    if (c == NULL) {
        fprintf(stderr, "cmmg_c_host: fmi2Instantiate returned NULL\n");
        return 3;
    }
    int success = simulate(&api, c, step, n, argc - 6, argv + 6);
    if (success && free_after_finalize) { /* rc 5: no Python to finalize */
        int finalized = finalize_python();
        printf("after_finalize_doStep=%d\n", (int)api.DoStep(c, (double)n * step, step, fmi2True));
        at_exit.api = api, at_exit.c = c;
        atexit(free_at_exit);
        printf("status=ok\n");
        return finalized ? 0 : 5;
    }
    api.FreeInstance(c);
    if (!success) {
        return 4;
    }
    printf("status=ok\n");
    return 0;
}
