/* FMI 2.0 shim in front of pythonfmu's library in lsffc-cosim's Python slave FMUs (FMI 2, Linux x86_64).
 *
 * This shim is the FMU's binary: it loads pythonfmu's library (@REAL@, beside it) on first use and forwards
 * every FMI 2 function to it unchanged, so that the exit fix of pyfmu_loader.c (inlined at the LOADER mark) runs in every host.
 * The forwarders are generated from fmi2FunctionTypes.h by lsffc_cosim.control.fmu_python (at the FORWARDERS mark).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
#include <string.h>
#include "fmi2Functions.h"

@LOADER@

@FORWARDERS@
