/*
 * FMI 2.0 co-simulation status shim for pythonfmu FMUs.
 *
 * pythonfmu's binary returns fmi2OK for every call whose Python method did not raise, so a
 * slave that refuses bad input (by logging an error instead of raising, because an exception
 * is fatal and corrupts pythonfmu's instance) can never make the host see fmi2Error. This
 * library sits in front of pythonfmu's binary, which the builder ships beside it as
 * SHIM_INNER_LIBRARY. It hands the inner library its own logger, remembers the highest status
 * logged during each call and returns max(inner status, logged status). It also enforces the
 * FMI 2.0 error state: after fmi2Error only inquiries, state restore and fmi2Reset are allowed.
 *
 * In a host that is not Python it also provides the CPython runtime that pythonfmu's binary
 * expects (see ensure_python and docs/c_host.md).
 *
 * Build (done by fmu_build.build):
 *   cc -std=c99 -O2 -fPIC -shared -fvisibility=hidden -pthread \
 *      -DSHIM_INNER_LIBRARY='"X_pythonfmu.so"' -DSHIM_GUID='"..."' \
 *      -DSHIM_PYTHON_VERSION='"3.11"' -DSHIM_LIBPYTHON='"/path/libpython3.11.so.1.0"' \
 *      -DSHIM_PYTHON_EXECUTABLE='"/path/bin/python3"' \
 *      fmi2_status_shim.c -ldl
 */

/* dladdr is a GNU extension; strdup/vsnprintf need POSIX declarations under -std=c99. */
#define _GNU_SOURCE

#include <dlfcn.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#ifndef SHIM_PYTHON_VERSION
#error "SHIM_PYTHON_VERSION (e.g. \"3.11\", the Python the FMU was built with) must be defined"
#endif
#ifndef SHIM_LIBPYTHON
#error "SHIM_LIBPYTHON (path or file name of that Python's shared library) must be defined"
#endif
#ifndef SHIM_PYTHON_EXECUTABLE
#error "SHIM_PYTHON_EXECUTABLE (sys.executable of that Python) must be defined"
#endif

#ifndef SHIM_INNER_LIBRARY
#error "SHIM_INNER_LIBRARY (file name of the wrapped pythonfmu library) must be defined"
#endif

/* Only the FMI functions are exported; helpers stay hidden so that two shims loaded into one
 * process (two FMUs) can never bind to each other's internals. */
#define SHIM_EXPORT __attribute__((visibility("default")))

/* ---- Minimal FMI 2.0 declarations (ABI-compatible with the standard's headers) ----------- */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef char fmi2Byte;

#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
    fmi2DoStepStatus,
    fmi2PendingStatus,
    fmi2LastSuccessfulTime,
    fmi2Terminated
} fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---- The wrapped library ------------------------------------------------------------------ */

typedef struct {
    void *handle;
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*Reset)(fmi2Component);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
    fmi2Status (*GetString)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Integer[]);
    fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Boolean[]);
    fmi2Status (*SetString)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
    fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
    fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
    fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
    fmi2Status (*GetDirectionalDerivative)(fmi2Component, const fmi2ValueReference[], size_t,
                                           const fmi2ValueReference[], size_t, const fmi2Real[],
                                           fmi2Real[]);
    fmi2Status (*SetRealInputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                          const fmi2Integer[], const fmi2Real[]);
    fmi2Status (*GetRealOutputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                           const fmi2Integer[], fmi2Real[]);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*CancelStep)(fmi2Component);
    fmi2Status (*GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status *);
    fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
    fmi2Status (*GetIntegerStatus)(fmi2Component, const fmi2StatusKind, fmi2Integer *);
    fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
    fmi2Status (*GetStringStatus)(fmi2Component, const fmi2StatusKind, fmi2String *);
} InnerApi;

/* Offsets let one loop resolve every symbol and report the first missing one by name. */
static const struct {
    const char *name;
    size_t offset;
} INNER_SYMBOLS[] = {
#define SHIM_SYMBOL(field) {"fmi2" #field, offsetof(InnerApi, field)}
    SHIM_SYMBOL(Instantiate),
    SHIM_SYMBOL(FreeInstance),
    SHIM_SYMBOL(SetupExperiment),
    SHIM_SYMBOL(EnterInitializationMode),
    SHIM_SYMBOL(ExitInitializationMode),
    SHIM_SYMBOL(Terminate),
    SHIM_SYMBOL(Reset),
    SHIM_SYMBOL(GetReal),
    SHIM_SYMBOL(GetInteger),
    SHIM_SYMBOL(GetBoolean),
    SHIM_SYMBOL(GetString),
    SHIM_SYMBOL(SetReal),
    SHIM_SYMBOL(SetInteger),
    SHIM_SYMBOL(SetBoolean),
    SHIM_SYMBOL(SetString),
    SHIM_SYMBOL(GetFMUstate),
    SHIM_SYMBOL(SetFMUstate),
    SHIM_SYMBOL(FreeFMUstate),
    SHIM_SYMBOL(SerializedFMUstateSize),
    SHIM_SYMBOL(SerializeFMUstate),
    SHIM_SYMBOL(DeSerializeFMUstate),
    SHIM_SYMBOL(GetDirectionalDerivative),
    SHIM_SYMBOL(SetRealInputDerivatives),
    SHIM_SYMBOL(GetRealOutputDerivatives),
    SHIM_SYMBOL(DoStep),
    SHIM_SYMBOL(CancelStep),
    SHIM_SYMBOL(GetStatus),
    SHIM_SYMBOL(GetRealStatus),
    SHIM_SYMBOL(GetIntegerStatus),
    SHIM_SYMBOL(GetBooleanStatus),
    SHIM_SYMBOL(GetStringStatus),
#undef SHIM_SYMBOL
};

/* ---- Per-instance state ------------------------------------------------------------------- */

typedef struct {
    /* Handed to the inner instance, which keeps a pointer to it: it must live as long as the
     * inner instance, hence it is stored here rather than on the stack of fmi2Instantiate. */
    fmi2CallbackFunctions innerCallbacks;
    /* A copy, so the host may release its struct after fmi2Instantiate. */
    fmi2CallbackFunctions host;
    char *instanceName;
    InnerApi api;
    fmi2Component inner;
    fmi2Status callStatus;   /* highest status logged during the current call */
    int debugLogging;        /* the host's choice; the inner instance always logs everything */
    size_t nCategories;      /* 0: all categories */
    char **categories;
    int errorState;          /* an earlier call returned fmi2Error or fmi2Fatal */
    /* pythonfmu frees its Python objects when a slave method raises (fmi2Fatal) but keeps the
     * dangling pointers; any later inner call, including fmi2Reset and fmi2FreeInstance, would
     * touch freed memory. Such an instance is never called into again. */
    int innerBroken;
    /* The slave recorded a SIGINT during the call (guarded.py's INTERRUPT_CATEGORY): raised
     * again in the host once pythonfmu has returned, where Python code of the host runs. */
    int interruptPending;
} ShimInstance;

/* Any object inside this library; dladdr on it names the file this code was loaded from. */
static const char shim_anchor = 0;

static const char *status_category(fmi2Status status)
{
    /* The categories pythonfmu declares in the modelDescription's LogCategories. */
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* The FMI logger takes a printf format; our messages are plain text, so '%' is doubled to
 * print literally in hosts that format (fmpy's logger proxy does). */
static void emit(const fmi2CallbackFunctions *host, const char *instanceName, fmi2Status status,
                 const char *category, const char *message)
{
    if (host == NULL || host->logger == NULL) {
        return;
    }
    if (category == NULL || category[0] == '\0') {
        category = status_category(status);
    }
    if (message == NULL) {
        message = "";
    }
    if (strchr(message, '%') == NULL) {
        host->logger(host->componentEnvironment, instanceName, status, category, message);
        return;
    }
    size_t length = strlen(message);
    char *escaped = malloc(2 * length + 1);
    if (escaped == NULL) {
        host->logger(host->componentEnvironment, instanceName, status, category, "%s", message);
        return;
    }
    char *out = escaped;
    for (const char *in = message; *in != '\0'; ++in) {
        *out++ = *in;
        if (*in == '%') {
            *out++ = '%';
        }
    }
    *out = '\0';
    host->logger(host->componentEnvironment, instanceName, status, category, escaped);
    free(escaped);
}

static void shim_log(const fmi2CallbackFunctions *host, const char *instanceName,
                     fmi2Status status, const char *format, ...)
{
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    emit(host, instanceName, status, status_category(status), message);
}

static int category_enabled(const ShimInstance *s, const char *category)
{
    if (s->nCategories == 0) {
        return 1;
    }
    if (category == NULL || category[0] == '\0') {
        return 0;
    }
    for (size_t i = 0; i < s->nCategories; ++i) {
        /* pythonfmu's "logAll" category means every message. */
        if (strcmp(s->categories[i], category) == 0 || strcmp(s->categories[i], "logAll") == 0) {
            return 1;
        }
    }
    return 0;
}

#define INTERRUPT_CATEGORY "cmmgInterrupt"

/* The logger given to the inner library. pythonfmu passes each Python message as the format
 * argument without variadic arguments, so it is treated as plain text and never formatted. */
static void inner_logger(fmi2ComponentEnvironment env, fmi2String instanceName,
                         fmi2Status status, fmi2String category, fmi2String message, ...)
{
    (void)instanceName; /* our own copy, identical */
    ShimInstance *s = env;
    if (s == NULL) {
        return;
    }
    if (category != NULL && strcmp(category, INTERRUPT_CATEGORY) == 0) {
        s->interruptPending = 1;
        return;
    }
    if (status > s->callStatus && status <= fmi2Fatal) {
        s->callStatus = status;
    }
    /* Problems always reach the host; chatter only if the host asked for it. */
    if (status >= fmi2Warning || (s->debugLogging && category_enabled(s, category))) {
        emit(&s->host, s->instanceName, status, category, message);
    }
}

/* ---- Call protocol ------------------------------------------------------------------------ */

static int python_alive(void);
static void log_python_gone(const ShimInstance *s, fmi2Status status, const char *function);

enum { REFUSED_IN_ERROR_STATE = 0, ALLOWED_IN_ERROR_STATE = 1 };

/* Returns nonzero if the inner function may be called; logs why not otherwise. */
static int enter(ShimInstance *s, const char *function, int allowedInErrorState)
{
    if (s == NULL) {
        return 0; /* no instance, hence no logger to tell */
    }
    if (!python_alive()) {
        log_python_gone(s, fmi2Error, function);
        return 0;
    }
    if (s->innerBroken) {
        shim_log(&s->host, s->instanceName, fmi2Error,
                 "%s refused: an earlier call ended with fmi2Fatal (an exception in the Python "
                 "slave); only fmi2FreeInstance is possible",
                 function);
        return 0;
    }
    if (s->errorState && !allowedInErrorState) {
        shim_log(&s->host, s->instanceName, fmi2Error,
                 "%s refused: the instance is in the error state after an earlier fmi2Error; "
                 "call fmi2Reset or restore a state with fmi2SetFMUstate",
                 function);
        return 0;
    }
    s->callStatus = fmi2OK;
    return 1;
}

static fmi2Status worse(fmi2Status a, fmi2Status b)
{
    return a > b ? a : b;
}

/* SIGINT for the host's Python handler, which runs at the host's next bytecode (after this
 * FMI call has returned). PyErr_SetInterruptEx needs no GIL; it ignores a signal that Python
 * does not handle (SIG_DFL or SIG_IGN). */
static void raise_pending_interrupt(ShimInstance *s)
{
    s->interruptPending = 0;
    void *symbol = dlsym(RTLD_DEFAULT, "PyErr_SetInterruptEx");
    if (symbol != NULL) {
        int (*set_interrupt)(int) = NULL;
        memcpy(&set_interrupt, &symbol, sizeof symbol);
        set_interrupt(SIGINT);
    }
}

/* Folds what was logged during the call into the inner status and updates the error state. */
static fmi2Status leave(ShimInstance *s, fmi2Status inner)
{
    if (s->interruptPending) {
        raise_pending_interrupt(s);
    }
    if (inner == fmi2Fatal) {
        s->innerBroken = 1;
    }
    fmi2Status status = worse(inner, s->callStatus);
    if (status == fmi2Error || status == fmi2Fatal) {
        s->errorState = 1;
    }
    return status;
}

/* pythonfmu delivers a slave's queued log messages at the end of each call, but not after
 * fmi2Instantiate and fmi2Reset, which construct the Python object. A message still queued at
 * fmi2FreeInstance is delivered through pythonfmu's logger after it has been destroyed (its
 * component destroys the logger before the slave): a crash. An empty fmi2GetReal runs only the
 * slave's get_real([]) and delivers the queue through our logger. */
static fmi2Status flush_log_queue(ShimInstance *s)
{
    fmi2ValueReference vr = 0;
    fmi2Real value = 0.0;
    return s->api.GetReal(s->inner, &vr, 0, &value);
}

static fmi2Status refuse_null(ShimInstance *s, const char *function, const char *argument)
{
    shim_log(&s->host, s->instanceName, fmi2Error, "%s: argument %s must not be NULL", function,
             argument);
    s->errorState = 1;
    return fmi2Error;
}

/* ---- pythonfmu's interpreter guard at process exit ---------------------------------------- */

/* pythonfmu 0.7.0 keeps its interpreter guard in a static std::shared_ptr and resets it again
 * in an __attribute__((destructor)) function. Its C++ symbols keep the library loaded until
 * exit, where the shared_ptr's static destructor (an atexit handler) runs first and frees the
 * guard, and the destructor function then resets the destroyed shared_ptr: a use after free
 * (valgrind: "Invalid read ... in finalizePythonInterpreter ... inside a block free'd" by
 * __run_exit_handlers), which now and then corrupts the heap and aborts the host at exit
 * ("corrupted double-linked list"). When the last instance of this FMU is freed, the shim
 * resets the guard itself, through the library's own exported finalizePythonInterpreter: the
 * shared_ptr is then empty at exit and both exit-time resets do nothing. The guard's
 * destructor only joins its worker thread, which has long finished: Python is always running
 * before pythonfmu looks (the host's, or the one ensure_python started), so pythonfmu never
 * initialised it and never finalises it. A later fmi2Instantiate makes a new guard. */

static pthread_mutex_t instances_lock = PTHREAD_MUTEX_INITIALIZER;
static size_t live_instances = 0;

static void count_instance(int delta, void *handle)
{
    pthread_mutex_lock(&instances_lock);
    live_instances = delta > 0 ? live_instances + 1 : live_instances - 1;
    if (delta < 0 && live_instances == 0 && handle != NULL) {
        void (*reset)(void) = NULL;
        void *symbol = dlsym(handle, "finalizePythonInterpreter");
        memcpy(&reset, &symbol, sizeof symbol); /* POSIX: same representation */
        if (reset != NULL) {
            reset();
        }
    }
    pthread_mutex_unlock(&instances_lock);
}

/* ---- Loading ------------------------------------------------------------------------------ */

static int load_inner(InnerApi *api, const fmi2CallbackFunctions *host, const char *name)
{
    Dl_info info;
    if (dladdr(&shim_anchor, &info) == 0 || info.dli_fname == NULL) {
        shim_log(host, name, fmi2Error, "cannot locate the FMU binary directory (dladdr failed)");
        return 0;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    size_t dirLength = slash == NULL ? 0 : (size_t)(slash - info.dli_fname) + 1;
    size_t pathSize = dirLength + sizeof SHIM_INNER_LIBRARY;
    char *path = malloc(pathSize);
    if (path == NULL) {
        shim_log(host, name, fmi2Error, "out of memory");
        return 0;
    }
    memcpy(path, info.dli_fname, dirLength);
    memcpy(path + dirLength, SHIM_INNER_LIBRARY, sizeof SHIM_INNER_LIBRARY);

    /* RTLD_LOCAL: the inner fmi2* symbols must not become visible to (and shadow) other FMUs. */
    api->handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (api->handle == NULL) {
        shim_log(host, name, fmi2Error, "cannot load %s: %s", path, dlerror());
        free(path);
        return 0;
    }
    for (size_t i = 0; i < sizeof INNER_SYMBOLS / sizeof INNER_SYMBOLS[0]; ++i) {
        void *symbol = dlsym(api->handle, INNER_SYMBOLS[i].name);
        if (symbol == NULL) {
            shim_log(host, name, fmi2Error, "%s lacks %s", path, INNER_SYMBOLS[i].name);
            dlclose(api->handle);
            api->handle = NULL;
            free(path);
            return 0;
        }
        /* POSIX guarantees object and function pointers share a representation. */
        memcpy((char *)api + INNER_SYMBOLS[i].offset, &symbol, sizeof symbol);
    }
    free(path);
    return 1;
}

static void free_categories(ShimInstance *s)
{
    for (size_t i = 0; i < s->nCategories; ++i) {
        free(s->categories[i]);
    }
    free(s->categories);
    s->categories = NULL;
    s->nCategories = 0;
}

static void free_shim(ShimInstance *s)
{
    free_categories(s);
    free(s->instanceName);
    free(s);
}

/* ---- The CPython runtime in a host that is not Python ----------------------------------- */

/* pythonfmu's binary does not link libpython: it takes the CPython API from the symbols already
 * global in the process, as in a Python host. In any other host it fails to load ("undefined
 * symbol: _Py_NoneStruct"). And when it finds no interpreter running it starts one that its
 * library destructor finalizes at process exit, after the C++ extension modules of scipy have
 * been destroyed: the host crashes at exit (SIGSEGV in Py_FinalizeEx, 14 of 20 runs of
 * tests/c_host). So before the inner library is loaded, the shim makes libpython global
 * (RTLD_GLOBAL) and starts the interpreter itself, without signal handlers (the host keeps
 * its SIGINT) and never finalizes it; pythonfmu then finds it running and leaves it alone.
 * The interpreter is named after the one that built the FMU, so that it finds the same
 * standard library and site-packages (a venv's too) instead of the first python3 on PATH. */

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;

static void *python_symbol(const char *name)
{
    return dlsym(RTLD_DEFAULT, name);
}

static int make_libpython_global(const fmi2CallbackFunctions *host, const char *name)
{
    if (python_symbol("Py_IsInitialized") != NULL) {
        return 1; /* a Python host, or libpython linked or preloaded by the host */
    }
    /* First the build machine's library, then whatever the loader finds under its name. */
    const char *base = strrchr(SHIM_LIBPYTHON, '/');
    base = base == NULL ? SHIM_LIBPYTHON : base + 1;
    if (dlopen(SHIM_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL) == NULL &&
        dlopen(base, RTLD_NOW | RTLD_GLOBAL) == NULL) {
        shim_log(host, name, fmi2Error,
                 "fmi2Instantiate: this FMU runs Python " SHIM_PYTHON_VERSION
                 " code and needs its shared library, but neither " SHIM_LIBPYTHON
                 " nor %s can be loaded (%s); add its directory to LD_LIBRARY_PATH or preload "
                 "it with LD_PRELOAD (docs/c_host.md)",
                 base, dlerror());
        return 0;
    }
    return 1;
}

/* Py_InitializeEx aborts the process when it cannot find the standard library; a wrong
 * PYTHONHOME is the usual cause and is refused here instead. */
static int python_home_usable(const fmi2CallbackFunctions *host, const char *name)
{
    const char *home = getenv("PYTHONHOME");
    if (home == NULL || home[0] == '\0') {
        return 1;
    }
    size_t length = strcspn(home, ":"); /* PYTHONHOME may be prefix:exec_prefix */
    char path[4096];
    int n = snprintf(path, sizeof path, "%.*s/lib/python" SHIM_PYTHON_VERSION "/encodings",
                     (int)length, home);
    if (n > 0 && (size_t)n < sizeof path) {
        FILE *probe = fopen(path, "r"); /* opening a directory for reading works on Linux */
        if (probe != NULL) {
            fclose(probe);
            return 1;
        }
    }
    shim_log(host, name, fmi2Error,
             "fmi2Instantiate: PYTHONHOME=%s has no Python " SHIM_PYTHON_VERSION
             " standard library (no %s); the interpreter would abort the process",
             home, path);
    return 0;
}

static int start_python(const fmi2CallbackFunctions *host, const char *name)
{
    int (*is_initialized)(void) = NULL;
    void *(*decode)(const char *, size_t *) = NULL;
    void (*set_program_name)(const void *) = NULL;
    void (*initialize)(int) = NULL;
    void *(*save_thread)(void) = NULL;
    const char *names[] = {"Py_IsInitialized", "Py_DecodeLocale", "Py_SetProgramName",
                           "Py_InitializeEx", "PyEval_SaveThread"};
    void *targets[] = {&is_initialized, &decode, &set_program_name, &initialize, &save_thread};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
        void *symbol = python_symbol(names[i]);
        if (symbol == NULL) {
            shim_log(host, name, fmi2Error, "fmi2Instantiate: libpython lacks %s", names[i]);
            return 0;
        }
        memcpy(targets[i], &symbol, sizeof symbol);
    }
    if (is_initialized()) {
        return 1;
    }
    if (!python_home_usable(host, name)) {
        return 0;
    }
    /* Kept for the interpreter's lifetime, as Py_SetProgramName requires. */
    void *program = decode(SHIM_PYTHON_EXECUTABLE, NULL);
    if (program != NULL) {
        set_program_name(program);
    }
    initialize(0);
    save_thread(); /* release the GIL: pythonfmu takes it per call, from any thread */
    return 1;
}

static int ensure_python(const fmi2CallbackFunctions *host, const char *name)
{
    pthread_mutex_lock(&python_lock);
    int ready = make_libpython_global(host, name) && start_python(host, name);
    pthread_mutex_unlock(&python_lock);
    return ready;
}

static void *default_allocate(size_t count, size_t size)
{
    return calloc(count, size);
}

/* ---- The interpreter's lifetime ----------------------------------------------------------- */

/* pythonfmu takes the GIL with PyGILState_Ensure in every call. After Py_FinalizeEx (a host that
 * frees its FMUs from a C++ static destructor or an atexit handler, as OMSimulator does) that
 * dereferences the interpreter that is gone (PyThreadState_New(interp=0x0)): a crash at exit.
 * Once Python has run, every entry point first asks whether it still does, and refuses (or, in
 * fmi2FreeInstance, leaks) if not. */

static int (*py_is_initialized)(void) = NULL;
static int (*py_is_finalizing)(void) = NULL;
static int python_has_run = 0;

static void resolve_python_liveness(void)
{
    void *symbol = python_symbol("Py_IsInitialized");
    memcpy(&py_is_initialized, &symbol, sizeof symbol);
    symbol = python_symbol("Py_IsFinalizing"); /* public from 3.13 */
    if (symbol == NULL) {
        symbol = python_symbol("_Py_IsFinalizing");
    }
    memcpy(&py_is_finalizing, &symbol, sizeof symbol);
}

/* Nonzero while the interpreter this FMU runs in is usable. */
static int python_alive(void)
{
    if (!python_has_run || py_is_initialized == NULL) {
        return 1; /* before the first fmi2Instantiate nothing of Python is called */
    }
    return py_is_initialized() && (py_is_finalizing == NULL || !py_is_finalizing());
}


/* A logger that is a Python function (fmpy's is a ctypes callback, in memory of no loaded
 * object) needs the interpreter too; then the reason goes to stderr instead. */
static void log_python_gone(const ShimInstance *s, fmi2Status status, const char *function)
{
    static const char format[] =
        "%s refused: the Python interpreter this FMU runs in has been finalized (Py_FinalizeEx "
        "ran, e.g. at process exit); free FMU instances before the interpreter shuts down";
    Dl_info info;
    void *logger = NULL;
    memcpy(&logger, &s->host.logger, sizeof logger);
    if (logger != NULL && dladdr(logger, &info) != 0 && info.dli_fname != NULL) {
        shim_log(&s->host, s->instanceName, status, format, function);
    } else {
        fprintf(stderr, "%s: ", s->instanceName);
        fprintf(stderr, format, function);
        fputc('\n', stderr);
    }
}

/* ---- The resource location ---------------------------------------------------------------- */

static int hex_digit(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The file system path of a "file:" URI (RFC 8089 over RFC 3986): "file:///p", "file://localhost/p"
 * or "file:/p", percent-escapes decoded. A resource location has no query or fragment, so '?' and
 * '#' are path characters here, which is also what a host that does not encode them means.
 * Returns a malloc'd path, or NULL with the reason in `why`. pythonfmu itself only strips
 * "file://" and turns "%20" into a space: fmpy's pathlib-encoded URI of a directory with a
 * non-ASCII letter, '#', '%' or ';' then names no directory, and pythonfmu crashes. */
static char *resource_path(const char *uri, const char **why)
{
    const char *rest = NULL;
    if (strncmp(uri, "file:///", 8) == 0) {
        rest = uri + 7;
    } else if (strncmp(uri, "file://localhost/", 17) == 0) {
        rest = uri + 16;
    } else if (strncmp(uri, "file:/", 6) == 0 && uri[6] != '/') {
        rest = uri + 5;
    } else {
        *why = "is not a file URI of an absolute local path (file:///...)";
        return NULL;
    }
    char *path = malloc(strlen(rest) + 1);
    if (path == NULL) {
        *why = "cannot be decoded: out of memory";
        return NULL;
    }
    char *out = path;
    for (const char *in = rest; *in != '\0'; ++in) {
        if (*in != '%') {
            *out++ = *in;
            continue;
        }
        int high = hex_digit(in[1]);
        int low = high < 0 ? -1 : hex_digit(in[2]);
        if (low < 0 || (high == 0 && low == 0)) {
            free(path);
            *why = "has a '%' that is not a percent-escape of a byte other than NUL";
            return NULL;
        }
        *out++ = (char)(high * 16 + low);
        in += 2;
    }
    *out = '\0';
    while (out > path + 1 && out[-1] == '/') { /* "resources/" is the same directory */
        *--out = '\0';
    }
    return path;
}

/* pythonfmu turns every "%20" of what it is given into a space and drops a "file://": a path
 * containing either would reach it changed. */
static int pythonfmu_keeps(const char *path)
{
    return strstr(path, "%20") == NULL && strstr(path, "file://") == NULL;
}

static int regular_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* The first line of resources/slavemodule.txt, if it is a Python identifier (ASCII). */
static int read_slave_module(const char *resources, char *module, size_t size)
{
    char path[4096];
    if ((size_t)snprintf(path, sizeof path, "%s/slavemodule.txt", resources) >= sizeof path ||
        !regular_file(path)) {
        return 0;
    }
    FILE *file = fopen(path, "r");
    if (file == NULL) {
        return 0;
    }
    int got = fgets(module, (int)size, file) != NULL;
    fclose(file);
    if (!got) {
        return 0;
    }
    module[strcspn(module, "\r\n")] = '\0';
    if (module[0] == '\0' || (module[0] >= '0' && module[0] <= '9')) {
        return 0;
    }
    for (const char *c = module; *c != '\0'; ++c) {
        if (!(*c == '_' || (*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
              (*c >= '0' && *c <= '9'))) {
            return 0;
        }
    }
    return 1;
}

/* ---- The slave module, imported before pythonfmu is called ------------------------------- */

/* pythonfmu 0.7.0 imports the module and takes its class without checking either result, then
 * calls PyObject_Call on NULL: a missing module, an import error in it or a missing class is a
 * segmentation fault of the host. The shim imports the module itself under the GIL first
 * (pythonfmu then finds it in sys.modules) and logs what Python said if it fails. */

typedef void *PyObj;

static char *python_error_text(void)
{
    void (*fetch)(PyObj *, PyObj *, PyObj *) = NULL;
    PyObj (*to_str)(PyObj) = NULL;
    const char *(*as_utf8)(PyObj) = NULL;
    void (*decref)(PyObj) = NULL;
    void (*clear)(void) = NULL;
    const char *names[] = {"PyErr_Fetch", "PyObject_Str", "PyUnicode_AsUTF8", "Py_DecRef",
                           "PyErr_Clear"};
    void *targets[] = {&fetch, &to_str, &as_utf8, &decref, &clear};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
        void *symbol = python_symbol(names[i]);
        if (symbol == NULL) {
            return NULL;
        }
        memcpy(targets[i], &symbol, sizeof symbol);
    }
    PyObj type = NULL, value = NULL, traceback = NULL;
    fetch(&type, &value, &traceback);
    char *text = NULL;
    PyObj str = value != NULL ? to_str(value) : NULL;
    const char *utf8 = str != NULL ? as_utf8(str) : NULL;
    if (utf8 != NULL) {
        text = malloc(strlen(utf8) + 1);
        if (text != NULL) {
            strcpy(text, utf8);
        }
    }
    clear();
    PyObj owned[] = {str, type, value, traceback};
    for (size_t i = 0; i < sizeof owned / sizeof owned[0]; ++i) {
        if (owned[i] != NULL) {
            decref(owned[i]);
        }
    }
    return text;
}

/* 1 if `module` imports from `resources` (then cached in sys.modules), else 0 with a logged reason. */
static int import_slave(const fmi2CallbackFunctions *host, const char *name,
                        const char *resources, const char *module)
{
    int (*ensure)(void) = NULL;
    void (*release)(int) = NULL;
    PyObj (*sys_get)(const char *) = NULL;
    PyObj (*from_string)(const char *) = NULL;
    int (*insert)(PyObj, long, PyObj) = NULL;
    PyObj (*get_item)(PyObj, long) = NULL;
    int (*del_item)(PyObj, long) = NULL;
    PyObj (*import)(const char *) = NULL;
    void (*decref)(PyObj) = NULL;
    const char *names[] = {"PyGILState_Ensure", "PyGILState_Release", "PySys_GetObject",
                           "PyUnicode_FromString", "PyList_Insert", "PyList_GetItem",
                           "PySequence_DelItem", "PyImport_ImportModule", "Py_DecRef"};
    void *targets[] = {&ensure, &release, &sys_get, &from_string, &insert, &get_item,
                       &del_item, &import, &decref};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
        void *symbol = python_symbol(names[i]);
        if (symbol == NULL) {
            shim_log(host, name, fmi2Error, "fmi2Instantiate: libpython lacks %s", names[i]);
            return 0;
        }
        memcpy(targets[i], &symbol, sizeof symbol);
    }
    int gil = ensure();
    int ok = 0;
    char *error = NULL;
    PyObj entry = from_string(resources); /* as pythonfmu converts it: strict UTF-8 */
    PyObj path = sys_get("path");         /* borrowed */
    if (entry == NULL) {
        error = python_error_text();
        shim_log(host, name, fmi2Error,
                 "fmi2Instantiate: the resource directory %s is not valid UTF-8, which pythonfmu "
                 "requires (%s)",
                 resources, error == NULL ? "?" : error);
    } else if (path == NULL || insert(path, 0, entry) != 0) {
        error = python_error_text();
        shim_log(host, name, fmi2Error, "fmi2Instantiate: cannot extend sys.path (%s)",
                 error == NULL ? "?" : error);
    } else {
        PyObj imported = import(module);
        if (imported == NULL) {
            error = python_error_text();
            shim_log(host, name, fmi2Error,
                     "fmi2Instantiate: the slave module %s (resources/%s.py) does not import: %s",
                     module, module, error == NULL ? "?" : error);
        } else {
            decref(imported);
            ok = 1;
        }
        if (get_item(path, 0) == entry) { /* pythonfmu adds the directory itself */
            del_item(path, 0);
        }
    }
    if (entry != NULL) {
        decref(entry);
    }
    free(error);
    release(gil);
    return ok;
}

/* The resource location as the path pythonfmu will use, checked so that pythonfmu cannot fail
 * on it; NULL (after logging why) if it is not usable. */
static char *checked_resources(const fmi2CallbackFunctions *host, const char *name,
                               const char *uri)
{
    const char *why = NULL;
    char *resources = resource_path(uri, &why);
    if (resources == NULL) {
        shim_log(host, name, fmi2Error, "fmi2Instantiate: fmuResourceLocation %s %s", uri, why);
        return NULL;
    }
    char module[256];
    char source[4096 + 300];
    struct stat st;
    if (stat(resources, &st) != 0 || !S_ISDIR(st.st_mode)) {
        shim_log(host, name, fmi2Error,
                 "fmi2Instantiate: fmuResourceLocation %s names %s, which is no directory", uri,
                 resources);
    } else if (!pythonfmu_keeps(resources)) {
        shim_log(host, name, fmi2Error,
                 "fmi2Instantiate: the resource directory %s contains \"%%20\" or \"file://\", "
                 "which pythonfmu would rewrite; unzip the FMU elsewhere",
                 resources);
    } else if (!read_slave_module(resources, module, sizeof module)) {
        shim_log(host, name, fmi2Error,
                 "fmi2Instantiate: %s/slavemodule.txt is missing or its first line is not a "
                 "Python module name",
                 resources);
    } else if ((size_t)snprintf(source, sizeof source, "%s/%s.py", resources, module) >=
                   sizeof source ||
               !regular_file(source)) {
        shim_log(host, name, fmi2Error,
                 "fmi2Instantiate: the slave module %s named by slavemodule.txt has no file %s",
                 module, source);
    } else if (import_slave(host, name, resources, module)) {
        return resources;
    }
    free(resources);
    return NULL;
}

/* ---- Exported FMI 2.0 functions ----------------------------------------------------------- */

SHIM_EXPORT const char *fmi2GetTypesPlatform(void)
{
    return "default";
}

SHIM_EXPORT const char *fmi2GetVersion(void)
{
    return "2.0";
}

SHIM_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName == NULL ? "" : instanceName;
    if (functions == NULL) {
        return NULL;
    }
    if (instanceName == NULL || fmuResourceLocation == NULL) {
        shim_log(functions, name, fmi2Error,
                 "fmi2Instantiate: instanceName and fmuResourceLocation must not be NULL");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        shim_log(functions, name, fmi2Error,
                 "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
#ifdef SHIM_GUID
    /* pythonfmu does not check the GUID; the standard asks the FMU to. */
    if (fmuGUID == NULL || strcmp(fmuGUID, SHIM_GUID) != 0) {
        shim_log(functions, name, fmi2Error,
                 "fmi2Instantiate: GUID %s does not match this binary's %s",
                 fmuGUID == NULL ? "(null)" : fmuGUID, SHIM_GUID);
        return NULL;
    }
#endif

    ShimInstance *s = calloc(1, sizeof *s);
    char *nameCopy = malloc(strlen(instanceName) + 1);
    if (s == NULL || nameCopy == NULL) {
        shim_log(functions, name, fmi2Error, "fmi2Instantiate: out of memory");
        free(s);
        free(nameCopy);
        return NULL;
    }
    strcpy(nameCopy, instanceName);
    s->instanceName = nameCopy;
    s->host = *functions;
    s->debugLogging = loggingOn == fmi2True;
    if (!python_alive()) { /* starting a second interpreter would not bring the first back */
        log_python_gone(s, fmi2Error, "fmi2Instantiate");
        free_shim(s);
        return NULL;
    }
    if (!ensure_python(&s->host, s->instanceName)) {
        free_shim(s);
        return NULL;
    }
    pthread_mutex_lock(&python_lock);
    resolve_python_liveness();
    python_has_run = 1;
    pthread_mutex_unlock(&python_lock);
    char *resources = checked_resources(&s->host, s->instanceName, fmuResourceLocation);
    if (resources == NULL || !load_inner(&s->api, &s->host, s->instanceName)) {
        free(resources);
        free_shim(s);
        return NULL;
    }

    s->innerCallbacks.logger = inner_logger;
    s->innerCallbacks.allocateMemory =
        functions->allocateMemory != NULL ? functions->allocateMemory : default_allocate;
    s->innerCallbacks.freeMemory = functions->freeMemory != NULL ? functions->freeMemory : free;
    s->innerCallbacks.stepFinished = NULL; /* fmi2DoStep never returns fmi2Pending */
    s->innerCallbacks.componentEnvironment = s;

    /* The inner instance always logs everything; the shim decides what reaches the host. */
    /* A plain path, which pythonfmu passes on unchanged (checked_resources). */
    s->inner = s->api.Instantiate(s->instanceName, fmuType, fmuGUID, resources,
                                  &s->innerCallbacks, visible, fmi2True);
    free(resources);
    if (s->inner == NULL) {
        shim_log(&s->host, s->instanceName, fmi2Error,
                 "fmi2Instantiate: the Python slave could not be instantiated");
        dlclose(s->api.handle);
        free_shim(s);
        return NULL;
    }
    /* Messages of the slave's constructor belong to this call; an error among them means the
     * instance is unusable from the start. */
    s->callStatus = fmi2OK;
    fmi2Status status = flush_log_queue(s);
    status = worse(status, s->callStatus); /* read only after the flush has logged */
    if (status >= fmi2Error) {
        shim_log(&s->host, s->instanceName, fmi2Error,
                 "fmi2Instantiate: the Python slave reported an error while being constructed");
        if (status < fmi2Fatal) { /* after fatal the inner instance must not be touched */
            s->api.FreeInstance(s->inner);
            dlclose(s->api.handle);
        }
        free_shim(s);
        return NULL;
    }
    count_instance(+1, NULL);
    return s;
}

SHIM_EXPORT void fmi2FreeInstance(fmi2Component c)
{
    ShimInstance *s = c;
    if (s == NULL) {
        return;
    }
    if (!python_alive()) {
        /* The inner instance's Python objects went with the interpreter; freeing them would
         * crash the host. Its memory is leaked, at exit. */
        log_python_gone(s, fmi2Warning, "fmi2FreeInstance");
        count_instance(-1, NULL);
        free_shim(s);
        return;
    }
    if (!s->innerBroken && flush_log_queue(s) == fmi2Fatal) {
        s->innerBroken = 1;
    }
    if (s->innerBroken) {
        /* Leaking the inner instance (and keeping its library loaded) is the only safe choice:
         * its destructor would release already freed Python objects again. */
        count_instance(-1, NULL);
        free_shim(s);
        return;
    }
    s->api.FreeInstance(s->inner);
    count_instance(-1, s->api.handle); /* before dlclose: the handle must still be open */
    dlclose(s->api.handle);
    free_shim(s);
}

SHIM_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetDebugLogging", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nCategories > 0 && categories == NULL) {
        return refuse_null(s, "fmi2SetDebugLogging", "categories");
    }
    char **copy = NULL;
    if (nCategories > 0) {
        copy = calloc(nCategories, sizeof *copy);
        if (copy == NULL) {
            shim_log(&s->host, s->instanceName, fmi2Error, "fmi2SetDebugLogging: out of memory");
            return fmi2Error;
        }
        for (size_t i = 0; i < nCategories; ++i) {
            const char *category = categories[i] == NULL ? "" : categories[i];
            copy[i] = malloc(strlen(category) + 1);
            if (copy[i] == NULL) {
                for (size_t j = 0; j < i; ++j) {
                    free(copy[j]);
                }
                free(copy);
                shim_log(&s->host, s->instanceName, fmi2Error,
                         "fmi2SetDebugLogging: out of memory");
                return fmi2Error;
            }
            strcpy(copy[i], category);
        }
    }
    /* The inner instance keeps logging everything: filtering here is what lets errors reach
     * the host even when debug logging is off. */
    free_categories(s);
    s->categories = copy;
    s->nCategories = nCategories;
    s->debugLogging = loggingOn == fmi2True;
    return fmi2OK;
}

SHIM_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetupExperiment", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.SetupExperiment(s->inner, toleranceDefined, tolerance, startTime,
                                           stopTimeDefined, stopTime));
}

SHIM_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2EnterInitializationMode", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.EnterInitializationMode(s->inner));
}

SHIM_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2ExitInitializationMode", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.ExitInitializationMode(s->inner));
}

SHIM_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2Terminate", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.Terminate(s->inner));
}

SHIM_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2Reset", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    fmi2Status status = s->api.Reset(s->inner);
    if (status < fmi2Error) { /* the slave was constructed anew: its messages belong here */
        status = worse(status, flush_log_queue(s));
    }
    status = leave(s, status);
    if (status < fmi2Error) {
        s->errorState = 0;
    }
    return status;
}

SHIM_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetReal", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2GetReal", "vr/value");
    }
    return leave(s, s->api.GetReal(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetInteger", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2GetInteger", "vr/value");
    }
    return leave(s, s->api.GetInteger(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetBoolean", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2GetBoolean", "vr/value");
    }
    return leave(s, s->api.GetBoolean(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetString", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2GetString", "vr/value");
    }
    return leave(s, s->api.GetString(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetReal", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2SetReal", "vr/value");
    }
    return leave(s, s->api.SetReal(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetInteger", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2SetInteger", "vr/value");
    }
    return leave(s, s->api.SetInteger(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetBoolean", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2SetBoolean", "vr/value");
    }
    return leave(s, s->api.SetBoolean(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetString", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return refuse_null(s, "fmi2SetString", "vr/value");
    }
    for (size_t i = 0; i < nvr; ++i) {
        if (value[i] == NULL) { /* pythonfmu would raise on it: fatal */
            return refuse_null(s, "fmi2SetString", "value[i]");
        }
    }
    return leave(s, s->api.SetString(s->inner, vr, nvr, value));
}

SHIM_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetFMUstate", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (FMUstate == NULL) {
        return refuse_null(s, "fmi2GetFMUstate", "FMUstate");
    }
    /* pythonfmu always makes a new state and would leak a state given for re-use. */
    fmi2FMUstate previous = *FMUstate;
    fmi2FMUstate fresh = NULL;
    fmi2Status status = leave(s, s->api.GetFMUstate(s->inner, &fresh));
    if (status >= fmi2Error) {
        return status;
    }
    if (previous != NULL) {
        status = leave(s, worse(status, s->api.FreeFMUstate(s->inner, &previous)));
    }
    *FMUstate = fresh;
    return status;
}

SHIM_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetFMUstate", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (FMUstate == NULL) { /* pythonfmu would pass NULL to Python: fatal */
        return refuse_null(s, "fmi2SetFMUstate", "FMUstate");
    }
    fmi2Status status = leave(s, s->api.SetFMUstate(s->inner, FMUstate));
    if (status < fmi2Error) {
        s->errorState = 0;
    }
    return status;
}

SHIM_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2FreeFMUstate", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (FMUstate == NULL || *FMUstate == NULL) {
        return fmi2OK; /* nothing to free, as with free(NULL) */
    }
    fmi2Status status = leave(s, s->api.FreeFMUstate(s->inner, FMUstate));
    if (status < fmi2Error) {
        *FMUstate = NULL; /* the standard asks for it; pythonfmu does not do it */
    }
    return status;
}

SHIM_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                                  size_t *size)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SerializedFMUstateSize", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (FMUstate == NULL || size == NULL) {
        return refuse_null(s, "fmi2SerializedFMUstateSize", "FMUstate/size");
    }
    return leave(s, s->api.SerializedFMUstateSize(s->inner, FMUstate, size));
}

SHIM_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SerializeFMUstate", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (FMUstate == NULL || serializedState == NULL) {
        return refuse_null(s, "fmi2SerializeFMUstate", "FMUstate/serializedState");
    }
    /* pythonfmu copies exactly `size` bytes whatever the state's length: a larger buffer
     * would be filled by reading past the state, a smaller one would truncate it silently. */
    size_t needed = 0;
    fmi2Status status = leave(s, s->api.SerializedFMUstateSize(s->inner, FMUstate, &needed));
    if (status >= fmi2Error) {
        return status;
    }
    if (size < needed) {
        shim_log(&s->host, s->instanceName, fmi2Error,
                 "fmi2SerializeFMUstate: buffer of %zu bytes is smaller than the %zu bytes "
                 "reported by fmi2SerializedFMUstateSize",
                 size, needed);
        s->errorState = 1;
        return fmi2Error;
    }
    fmi2Status serialized = s->api.SerializeFMUstate(s->inner, FMUstate, serializedState, needed);
    return leave(s, worse(serialized, status));
}

SHIM_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                               size_t size, fmi2FMUstate *FMUstate)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2DeSerializeFMUstate", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (FMUstate == NULL || (size > 0 && serializedState == NULL)) {
        return refuse_null(s, "fmi2DeSerializeFMUstate", "serializedState/FMUstate");
    }
    fmi2FMUstate previous = *FMUstate;
    fmi2FMUstate fresh = NULL;
    fmi2Status status =
        leave(s, s->api.DeSerializeFMUstate(s->inner, serializedState, size, &fresh));
    if (status >= fmi2Error) {
        return status;
    }
    if (previous != NULL) { /* re-use means replace: pythonfmu would leak the old state */
        status = leave(s, worse(status, s->api.FreeFMUstate(s->inner, &previous)));
    }
    *FMUstate = fresh;
    return status;
}

SHIM_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown,
                                                    const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetDirectionalDerivative", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.GetDirectionalDerivative(s->inner, vUnknown_ref, nUnknown, vKnown_ref,
                                                    nKnown, dvKnown, dvUnknown));
}

SHIM_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2SetRealInputDerivatives", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.SetRealInputDerivatives(s->inner, vr, nvr, order, value));
}

SHIM_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetRealOutputDerivatives", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.GetRealOutputDerivatives(s->inner, vr, nvr, order, value));
}

SHIM_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2DoStep", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.DoStep(s->inner, currentCommunicationPoint, communicationStepSize,
                                  noSetFMUStatePriorToCurrentPoint));
}

SHIM_EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2CancelStep", REFUSED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    return leave(s, s->api.CancelStep(s->inner));
}

SHIM_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind,
                                     fmi2Status *value)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetStatus", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (value == NULL) {
        return refuse_null(s, "fmi2GetStatus", "value");
    }
    /* doStep never returns fmi2Pending, so no status is available to ask for. pythonfmu
     * answers fmi2Error, which would put a healthy instance in the error state; the
     * standard's answer for a status that is not available is fmi2Discard. */
    (void)kind;
    shim_log(&s->host, s->instanceName, fmi2Discard,
             "fmi2GetStatus: no asynchronous doStep, so no status is available");
    return fmi2Discard;
}

SHIM_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind,
                                         fmi2Real *value)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetRealStatus", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (value == NULL) {
        return refuse_null(s, "fmi2GetRealStatus", "value");
    }
    return leave(s, s->api.GetRealStatus(s->inner, kind, value));
}

SHIM_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind,
                                            fmi2Integer *value)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetIntegerStatus", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (value == NULL) {
        return refuse_null(s, "fmi2GetIntegerStatus", "value");
    }
    return leave(s, s->api.GetIntegerStatus(s->inner, kind, value));
}

SHIM_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind,
                                            fmi2Boolean *value)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetBooleanStatus", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (value == NULL) {
        return refuse_null(s, "fmi2GetBooleanStatus", "value");
    }
    return leave(s, s->api.GetBooleanStatus(s->inner, kind, value));
}

SHIM_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind,
                                           fmi2String *value)
{
    ShimInstance *s = c;
    if (!enter(s, "fmi2GetStringStatus", ALLOWED_IN_ERROR_STATE)) {
        return fmi2Error;
    }
    if (value == NULL) {
        return refuse_null(s, "fmi2GetStringStatus", "value");
    }
    return leave(s, s->api.GetStringStatus(s->inner, kind, value));
}
