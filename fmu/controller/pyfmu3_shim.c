/* FMI 3.0 shim in front of pythonfmu3's library in lsffc-cosim's Python slave FMUs (FMI 3).
 *
 * pythonfmu3 (0.3.4) throws a C++ exception from the FMI 3 functions it does not implement; thrown through
 * extern "C" that terminates the host process. This shim is the FMU's binary: it loads pythonfmu3's library
 * (@REAL@, beside it) on first use and forwards every FMI 3 function to it, except
 *   - fmi3GetNumberOfVariableDependencies / fmi3GetVariableDependencies: answered here from the ModelStructure
 *     (@NDEP@ outputs with their direct-feedthrough inputs, kind fmi3Dependent; any other variable has no
 *     dependencies), fmi3OK; a value reference above the FMU's largest (@MAXVR@) is fmi3Error;
 *   - the functions pythonfmu3 leaves unimplemented (listed in lsffc_cosim.control.fmu_python.SHIM_REFUSED):
 *     fmi3Error (getters/setters of types the FMU has no variables of: fmi3OK for zero references), no throw.
 * The forwarders are generated from fmi3FunctionTypes.h by lsffc_cosim.control.fmu_python (at the FORWARDERS mark).
 *
 * The loader of the real library and the exit fix: pyfmu_loader.c (inlined at the LOADER mark).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
#include <string.h>
#include "fmi3Functions.h"

@LOADER@

/* ModelStructure: output value reference, its dependencies dep_vr[dep_first[i] .. dep_first[i + 1]) */
static const fmi3ValueReference out_vr[@NDEP1@] = {@OUT_VR@};
static const size_t dep_first[@NDEP1P@] = {@DEP_FIRST@};
static const fmi3ValueReference dep_vr[@NDEPVR@] = {@DEP_VR@};

static size_t deps_of(fmi3ValueReference vr, size_t *first) {
    int i;
    *first = (size_t)-1;
    if (vr > @MAXVR@u) return 0;
    for (i = 0; i < @NDEP@; i++)
        if (out_vr[i] == vr) {
            *first = dep_first[i];
            return dep_first[i + 1] - dep_first[i];
        }
    *first = 0;
    return 0;
}

FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                                           size_t *nDependencies) {
    size_t first;
    if (!instance || !nDependencies) return fmi3Error;
    *nDependencies = deps_of(valueReference, &first);
    return first == (size_t)-1 ? fmi3Error : fmi3OK;
}

FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    size_t first, n, i;
    if (!instance) return fmi3Error;
    n = deps_of(dependent, &first);
    if (first == (size_t)-1 || n != nDependencies) return fmi3Error;
    if (n && (!elementIndicesOfDependent || !independents || !elementIndicesOfIndependents || !dependencyKinds))
        return fmi3Error;
    for (i = 0; i < n; i++) {
        elementIndicesOfDependent[i] = 0;
        independents[i] = dep_vr[first + i];
        elementIndicesOfIndependents[i] = 0;
        dependencyKinds[i] = fmi3Dependent;
    }
    return fmi3OK;
}

@FORWARDERS@
