/* Loader of pythonfmu's / pythonfmu3's own library (named in REAL_NAME, beside the shim) for the shims in front of it
 * (pyfmu2_shim.c, pyfmu3_shim.c; inlined at their LOADER mark when an FMU is built).
 *
 * Exit: pythonfmu (0.7) and pythonfmu3 (0.3.4) keep their interpreter state in a static std::shared_ptr, whose
 * destructor runs among the process's exit handlers, and reset that same shared_ptr again from their library
 * destructor (finalizePythonInterpreter), which runs later: a use after free that corrupts the heap of a host
 * exiting normally (valgrind: "Invalid read ... finalizePythonInterpreter ... inside a block free'd"; glibc aborts
 * about 1 exit in 100, "corrupted double-linked list"). Once the library is loaded, the shim registers an exit
 * handler that calls finalizePythonInterpreter first (exit handlers run last in, first out), so the shared_ptr is
 * already empty when both of the library's own clean-ups run.
 */
#include <stdlib.h>

static void *real_lib;
static const char REAL_NAME[] = "@REAL@";
static void (*real_finalize)(void);

static void finalize_before_static_destructors(void) {
    if (real_finalize) real_finalize();
}

static void *real_sym(const char *name) {
    if (!real_lib) {
        Dl_info info;
        char path[4096];
        const char *slash;
        size_t dir;
        if (!dladdr((void *)&real_sym, &info) || !info.dli_fname) return NULL;
        slash = strrchr(info.dli_fname, '/');
        dir = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
        if (dir + sizeof REAL_NAME > sizeof path) return NULL;
        memcpy(path, info.dli_fname, dir);
        memcpy(path + dir, REAL_NAME, sizeof REAL_NAME);
        real_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!real_lib) return NULL;
        *(void **)&real_finalize = dlsym(real_lib, "finalizePythonInterpreter");
        if (real_finalize) atexit(finalize_before_static_destructors);
    }
    return dlsym(real_lib, name);
}

