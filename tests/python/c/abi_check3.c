/* The FMI 3.0 counterpart of abi_check.c: compiled against FMPy's official FMI 3.0 headers and
 * linked against one FMU's shared library, it takes the address of every Co-Simulation and
 * common function as the header's function-pointer type (a missing or misnamed symbol fails the
 * link), then runs CYCLES instantiate/initialize/step/state/terminate/free cycles with a
 * logger (also the valgrind driver). Usage: abi_check3 TOKEN CYCLES STEPS */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

static int errors_logged = 0;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    if (status == fmi3Error) errors_logged++;
    if (getenv("ABI_CHECK_VERBOSE")) printf("%s %d: %s\n", category, status, message);
}

/* Every function an FMI 3.0 Co-Simulation FMU exports, as the header types it. */
static fmi3GetVersionTYPE *const getVersion = &fmi3GetVersion;
static fmi3SetDebugLoggingTYPE *const setDebugLogging = &fmi3SetDebugLogging;
static fmi3InstantiateCoSimulationTYPE *const instantiate = &fmi3InstantiateCoSimulation;
static fmi3FreeInstanceTYPE *const freeInstance = &fmi3FreeInstance;
static fmi3EnterInitializationModeTYPE *const enterInit = &fmi3EnterInitializationMode;
static fmi3ExitInitializationModeTYPE *const exitInit = &fmi3ExitInitializationMode;
static fmi3EnterEventModeTYPE *const enterEventMode = &fmi3EnterEventMode;
static fmi3TerminateTYPE *const terminate = &fmi3Terminate;
static fmi3ResetTYPE *const reset = &fmi3Reset;
static const void *const others[] = {
    (void *)(fmi3GetFloat32TYPE *)&fmi3GetFloat32, (void *)(fmi3GetFloat64TYPE *)&fmi3GetFloat64,
    (void *)(fmi3GetInt8TYPE *)&fmi3GetInt8, (void *)(fmi3GetUInt8TYPE *)&fmi3GetUInt8,
    (void *)(fmi3GetInt16TYPE *)&fmi3GetInt16, (void *)(fmi3GetUInt16TYPE *)&fmi3GetUInt16,
    (void *)(fmi3GetInt32TYPE *)&fmi3GetInt32, (void *)(fmi3GetUInt32TYPE *)&fmi3GetUInt32,
    (void *)(fmi3GetInt64TYPE *)&fmi3GetInt64, (void *)(fmi3GetUInt64TYPE *)&fmi3GetUInt64,
    (void *)(fmi3GetBooleanTYPE *)&fmi3GetBoolean, (void *)(fmi3GetStringTYPE *)&fmi3GetString,
    (void *)(fmi3GetBinaryTYPE *)&fmi3GetBinary, (void *)(fmi3GetClockTYPE *)&fmi3GetClock,
    (void *)(fmi3SetFloat32TYPE *)&fmi3SetFloat32, (void *)(fmi3SetFloat64TYPE *)&fmi3SetFloat64,
    (void *)(fmi3SetInt8TYPE *)&fmi3SetInt8, (void *)(fmi3SetUInt8TYPE *)&fmi3SetUInt8,
    (void *)(fmi3SetInt16TYPE *)&fmi3SetInt16, (void *)(fmi3SetUInt16TYPE *)&fmi3SetUInt16,
    (void *)(fmi3SetInt32TYPE *)&fmi3SetInt32, (void *)(fmi3SetUInt32TYPE *)&fmi3SetUInt32,
    (void *)(fmi3SetInt64TYPE *)&fmi3SetInt64, (void *)(fmi3SetUInt64TYPE *)&fmi3SetUInt64,
    (void *)(fmi3SetBooleanTYPE *)&fmi3SetBoolean, (void *)(fmi3SetStringTYPE *)&fmi3SetString,
    (void *)(fmi3SetBinaryTYPE *)&fmi3SetBinary, (void *)(fmi3SetClockTYPE *)&fmi3SetClock,
    (void *)(fmi3GetNumberOfVariableDependenciesTYPE *)&fmi3GetNumberOfVariableDependencies,
    (void *)(fmi3GetVariableDependenciesTYPE *)&fmi3GetVariableDependencies,
    (void *)(fmi3GetFMUStateTYPE *)&fmi3GetFMUState,
    (void *)(fmi3SetFMUStateTYPE *)&fmi3SetFMUState,
    (void *)(fmi3FreeFMUStateTYPE *)&fmi3FreeFMUState,
    (void *)(fmi3SerializedFMUStateSizeTYPE *)&fmi3SerializedFMUStateSize,
    (void *)(fmi3SerializeFMUStateTYPE *)&fmi3SerializeFMUState,
    (void *)(fmi3DeserializeFMUStateTYPE *)&fmi3DeserializeFMUState,
    (void *)(fmi3GetDirectionalDerivativeTYPE *)&fmi3GetDirectionalDerivative,
    (void *)(fmi3GetAdjointDerivativeTYPE *)&fmi3GetAdjointDerivative,
    (void *)(fmi3EnterConfigurationModeTYPE *)&fmi3EnterConfigurationMode,
    (void *)(fmi3ExitConfigurationModeTYPE *)&fmi3ExitConfigurationMode,
    (void *)(fmi3GetIntervalDecimalTYPE *)&fmi3GetIntervalDecimal,
    (void *)(fmi3GetIntervalFractionTYPE *)&fmi3GetIntervalFraction,
    (void *)(fmi3GetShiftDecimalTYPE *)&fmi3GetShiftDecimal,
    (void *)(fmi3GetShiftFractionTYPE *)&fmi3GetShiftFraction,
    (void *)(fmi3SetIntervalDecimalTYPE *)&fmi3SetIntervalDecimal,
    (void *)(fmi3SetIntervalFractionTYPE *)&fmi3SetIntervalFraction,
    (void *)(fmi3SetShiftDecimalTYPE *)&fmi3SetShiftDecimal,
    (void *)(fmi3SetShiftFractionTYPE *)&fmi3SetShiftFraction,
    (void *)(fmi3EvaluateDiscreteStatesTYPE *)&fmi3EvaluateDiscreteStates,
    (void *)(fmi3UpdateDiscreteStatesTYPE *)&fmi3UpdateDiscreteStates,
    (void *)(fmi3EnterStepModeTYPE *)&fmi3EnterStepMode,
    (void *)(fmi3GetOutputDerivativesTYPE *)&fmi3GetOutputDerivatives,
    (void *)(fmi3DoStepTYPE *)&fmi3DoStep,
};

_Static_assert(sizeof(fmi3Status) == sizeof(int), "fmi3Status");
_Static_assert(sizeof(fmi3Boolean) == 1, "fmi3Boolean");

#define CHECK(call)                                                        \
    do {                                                                   \
        fmi3Status s_ = (call);                                            \
        if (s_ != fmi3OK) {                                                \
            fprintf(stderr, "%s returned %d\n", #call, s_);                \
            return 1;                                                      \
        }                                                                  \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 4) return 2;
    const char *token = argv[1];
    int cycles = atoi(argv[2]), steps = atoi(argv[3]);
    if (strcmp(getVersion(), "3.0") != 0) return 3;
    for (size_t i = 0; i < sizeof others / sizeof others[0]; i++)
        if (!others[i]) return 3;
    for (int c = 0; c < cycles; c++) {
        fmi3Instance m = instantiate("abi", token, NULL, fmi3False, c == 0 ? fmi3True : fmi3False,
                                     fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
        if (!m) { fprintf(stderr, "instantiate failed\n"); return 4; }
        CHECK(setDebugLogging(m, fmi3False, 0, NULL));
        CHECK(enterInit(m, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        CHECK(exitInit(m));
        fmi3FMUState state = NULL;
        fmi3Boolean event, stop, early;
        fmi3Float64 last;
        for (int k = 0; k < steps; k++) {
            if (k == steps / 2) CHECK(fmi3GetFMUState(m, &state));
            CHECK(fmi3DoStep(m, k * 0.005, 0.005, fmi3True, &event, &stop, &early, &last));
            if (event || stop || early || last != k * 0.005 + 0.005) return 8;
        }
        if (state) {
            size_t size = 0;
            CHECK(fmi3SerializedFMUStateSize(m, state, &size));
            fmi3Byte *bytes = malloc(size);
            CHECK(fmi3SerializeFMUState(m, state, bytes, size));
            fmi3FMUState copy = NULL;
            CHECK(fmi3DeserializeFMUState(m, bytes, size, &copy));
            CHECK(fmi3SetFMUState(m, copy));
            CHECK(fmi3FreeFMUState(m, &copy));
            free(bytes);
        }
        fmi3ValueReference vr = 0;
        fmi3Float64 x = 0.0;
        /* misuse: logged, no crash */
        if (fmi3DoStep(m, 99.0, 0.005, fmi3True, &event, &stop, &early, &last) != fmi3Error)
            return 5;
        if (fmi3GetFloat64(m, &vr, 1, NULL, 1) != fmi3Error) return 6;
        if (fmi3GetFloat64(m, &vr, 1, &x, 2) != fmi3Error) return 6;
        if (enterEventMode(m) != fmi3Error) return 6;
        CHECK(terminate(m));
        CHECK(reset(m));
        freeInstance(m);  /* the saved state `state` is freed with its instance */
    }
    printf("ok cycles=%d errors_logged=%d\n", cycles, errors_logged);
    return errors_logged >= 4 * cycles ? 0 : 7;
}
