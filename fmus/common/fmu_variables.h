/* Variable table entries shared by every FMU: the generated model_variables.h fills a table of
 * these from the contract; fmi2_cs.c gets and sets values through it. No FMI types here. */
#ifndef FMU_VARIABLES_H
#define FMU_VARIABLES_H

#include <stddef.h>

typedef enum { VAR_REAL = 0, VAR_INTEGER = 1, VAR_BOOLEAN = 2 } VariableType;

typedef enum {
    CAUS_PARAMETER = 0,
    CAUS_INPUT = 1,
    CAUS_OUTPUT = 2,
    CAUS_LOCAL = 3
} VariableCausality;

typedef struct {
    const char *name;       /* scalar name, e.g. "q[3]" */
    unsigned int vr;        /* value reference (= index in the table) */
    VariableType type;
    VariableCausality causality;
    int tunable;            /* parameter that may change after initialization */
    size_t offset;          /* byte offset of the value in ModelData */
    double min, max;        /* declared range (inclusive) */
    int positive;           /* must be strictly greater than 0 */
} VariableInfo;

#endif /* FMU_VARIABLES_H */
