/* Internal to the FMI 3.0 layer: what fmi3_refused.c uses of fmi3_cs.c (not exported). */
#ifndef FMI3_CS_H
#define FMI3_CS_H

#include <stddef.h>

#include "fmi3Functions.h"

#ifdef __GNUC__
#define FMI3CS_INTERNAL __attribute__((visibility("hidden")))
#else
#define FMI3CS_INTERNAL
#endif

/* Log "fn: why" as an error, enter Terminated, return fmi3Error (fmi3Error for NULL too). */
FMI3CS_INTERNAL fmi3Status fmi3cs_refuse(fmi3Instance instance, const char *fn, const char *why);

/* fmi3Get<type> / fmi3Set<type> (set != 0) of a type the FMU has no variable of: the call-order
 * check, then fmi3OK for nvr = 0, else fmi3Error naming the first variable's real type. */
FMI3CS_INTERNAL fmi3Status fmi3cs_no_such_type(fmi3Instance instance, const char *fn,
                                               const char *type, int set,
                                               const fmi3ValueReference vr[], size_t nvr);

#endif /* FMI3_CS_H */
