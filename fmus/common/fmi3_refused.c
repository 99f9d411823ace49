/* The FMI 3.0 functions of what our FMUs do not offer, each refused with fmi3Error and a message
 * that says why (the standard: an illegal call returns fmi3Error), through fmi3_cs.c's call-order
 * check: types without variables (Float32, Int8..UInt64 but Int32, String, Binary, Clock: an empty
 * call is fine, any value reference names the variable's real type), Model Exchange and
 * Scheduled Execution, clocks, structural parameters, dependencies and derivatives. */
#include "fmi3_cs.h"

/* ------------------------------------------------------------------ types without variables */
#define NO_SUCH_GETTER(NAME, TYPE, CTYPE)                                                      \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             CTYPE values[], size_t nValues)                                   \
    {                                                                                          \
        (void)values; (void)nValues;                                                           \
        return fmi3cs_no_such_type(instance, "fmi3Get" #NAME, TYPE, 0, vr, nvr);               \
    }
#define NO_SUCH_SETTER(NAME, TYPE, CTYPE)                                                      \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const CTYPE values[], size_t nValues)                             \
    {                                                                                          \
        (void)values; (void)nValues;                                                           \
        return fmi3cs_no_such_type(instance, "fmi3Set" #NAME, TYPE, 1, vr, nvr);               \
    }

NO_SUCH_GETTER(Float32, "Float32", fmi3Float32)
NO_SUCH_GETTER(Int8, "Int8", fmi3Int8)
NO_SUCH_GETTER(UInt8, "UInt8", fmi3UInt8)
NO_SUCH_GETTER(Int16, "Int16", fmi3Int16)
NO_SUCH_GETTER(UInt16, "UInt16", fmi3UInt16)
NO_SUCH_GETTER(UInt32, "UInt32", fmi3UInt32)
NO_SUCH_GETTER(Int64, "Int64", fmi3Int64)
NO_SUCH_GETTER(UInt64, "UInt64", fmi3UInt64)
NO_SUCH_GETTER(String, "String", fmi3String)
NO_SUCH_SETTER(Float32, "Float32", fmi3Float32)
NO_SUCH_SETTER(Int8, "Int8", fmi3Int8)
NO_SUCH_SETTER(UInt8, "UInt8", fmi3UInt8)
NO_SUCH_SETTER(Int16, "Int16", fmi3Int16)
NO_SUCH_SETTER(UInt16, "UInt16", fmi3UInt16)
NO_SUCH_SETTER(UInt32, "UInt32", fmi3UInt32)
NO_SUCH_SETTER(Int64, "Int64", fmi3Int64)
NO_SUCH_SETTER(UInt64, "UInt64", fmi3UInt64)
NO_SUCH_SETTER(String, "String", fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return fmi3cs_no_such_type(instance, "fmi3GetBinary", "Binary", 0, vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return fmi3cs_no_such_type(instance, "fmi3SetBinary", "Binary", 1, vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return fmi3cs_no_such_type(instance, "fmi3GetClock", "Clock", 0, vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return fmi3cs_no_such_type(instance, "fmi3SetClock", "Clock", 1, vr, nvr);
}

/* ------------------------------------------------------------------ interfaces and capabilities */
#define NOT_CS "Model Exchange only; this is a Co-Simulation instance"
#define NO_CLOCKS "the FMU has no clocks"
#define NO_STRUCTURAL "the FMU has no structural parameters"

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                               size_t *nDependencies)
{
    (void)vr; (void)nDependencies;
    return fmi3cs_refuse(instance, "fmi3GetNumberOfVariableDependencies",
                       "not provided (providesPerElementDependencies = false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return fmi3cs_refuse(instance, "fmi3GetVariableDependencies",
                       "not provided (providesPerElementDependencies = false)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return fmi3cs_refuse(instance, "fmi3GetDirectionalDerivative",
                       "not provided (providesDirectionalDerivatives = false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return fmi3cs_refuse(instance, "fmi3GetAdjointDerivative",
                       "not provided (providesAdjointDerivatives = false)");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return fmi3cs_refuse(instance, "fmi3EnterConfigurationMode", NO_STRUCTURAL);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return fmi3cs_refuse(instance, "fmi3ExitConfigurationMode", NO_STRUCTURAL);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return fmi3cs_refuse(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return fmi3cs_refuse(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return fmi3cs_refuse(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return fmi3cs_refuse(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return fmi3cs_refuse(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return fmi3cs_refuse(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return fmi3cs_refuse(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return fmi3cs_refuse(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return fmi3cs_refuse(instance, "fmi3EnterContinuousTimeMode", NOT_CS);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return fmi3cs_refuse(instance, "fmi3CompletedIntegratorStep", NOT_CS);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return fmi3cs_refuse(instance, "fmi3SetTime", NOT_CS);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return fmi3cs_refuse(instance, "fmi3SetContinuousStates", NOT_CS);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return fmi3cs_refuse(instance, "fmi3GetContinuousStateDerivatives", NOT_CS);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return fmi3cs_refuse(instance, "fmi3GetEventIndicators", NOT_CS);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return fmi3cs_refuse(instance, "fmi3GetContinuousStates", NOT_CS);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return fmi3cs_refuse(instance, "fmi3GetNominalsOfContinuousStates", NOT_CS);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return fmi3cs_refuse(instance, "fmi3GetNumberOfEventIndicators", NOT_CS);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return fmi3cs_refuse(instance, "fmi3GetNumberOfContinuousStates", NOT_CS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return fmi3cs_refuse(instance, "fmi3ActivateModelPartition",
                       "Scheduled Execution only; this is a Co-Simulation instance");
}
