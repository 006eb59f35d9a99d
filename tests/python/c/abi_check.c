/* Compiled against FMPy's official FMI 2.0 headers and linked against one FMU's shared library:
 * takes the address of every exported function as the header's function-pointer type (a missing
 * or misnamed symbol fails the link), checks struct layouts, then runs CYCLES
 * instantiate/setup/step/terminate/free cycles with a real C variadic logger (also the valgrind
 * driver). Usage: abi_check GUID CYCLES STEPS */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static int errors_logged = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char buffer[2048];
    va_list args;
    va_start(args, message);
    vsnprintf(buffer, sizeof buffer, message, args);
    va_end(args);
    (void)env;
    if (status == fmi2Error) errors_logged++;
    if (getenv("ABI_CHECK_VERBOSE")) printf("[%s] %s %d: %s\n", name, category, status, buffer);
}

struct table {
    fmi2GetTypesPlatformTYPE *getTypesPlatform;
    fmi2GetVersionTYPE *getVersion;
    fmi2SetDebugLoggingTYPE *setDebugLogging;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetFMUstateTYPE *getFMUstate;
    fmi2SetFMUstateTYPE *setFMUstate;
    fmi2FreeFMUstateTYPE *freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *deSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *getDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *setRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *getRealOutputDerivatives;
    fmi2DoStepTYPE *doStep;
    fmi2CancelStepTYPE *cancelStep;
    fmi2GetStatusTYPE *getStatus;
    fmi2GetRealStatusTYPE *getRealStatus;
    fmi2GetIntegerStatusTYPE *getIntegerStatus;
    fmi2GetBooleanStatusTYPE *getBooleanStatus;
    fmi2GetStringStatusTYPE *getStringStatus;
};

static const struct table F = {
    &fmi2GetTypesPlatform, &fmi2GetVersion, &fmi2SetDebugLogging, &fmi2Instantiate,
    &fmi2FreeInstance, &fmi2SetupExperiment, &fmi2EnterInitializationMode,
    &fmi2ExitInitializationMode, &fmi2Terminate, &fmi2Reset, &fmi2GetReal, &fmi2GetInteger,
    &fmi2GetBoolean, &fmi2GetString, &fmi2SetReal, &fmi2SetInteger, &fmi2SetBoolean,
    &fmi2SetString, &fmi2GetFMUstate, &fmi2SetFMUstate, &fmi2FreeFMUstate,
    &fmi2SerializedFMUstateSize, &fmi2SerializeFMUstate, &fmi2DeSerializeFMUstate,
    &fmi2GetDirectionalDerivative, &fmi2SetRealInputDerivatives, &fmi2GetRealOutputDerivatives,
    &fmi2DoStep, &fmi2CancelStep, &fmi2GetStatus, &fmi2GetRealStatus, &fmi2GetIntegerStatus,
    &fmi2GetBooleanStatus, &fmi2GetStringStatus,
};

/* The layouts the Rust side asserts (fmu/fmi2-abi/src/lib.rs). */
_Static_assert(sizeof(fmi2CallbackFunctions) == 40, "fmi2CallbackFunctions");
_Static_assert(sizeof(fmi2EventInfo) == 32, "fmi2EventInfo");
_Static_assert(sizeof(fmi2Status) == sizeof(int), "fmi2Status");

#define CHECK(call)                                                        \
    do {                                                                   \
        fmi2Status s_ = (call);                                            \
        if (s_ != fmi2OK) {                                                \
            fprintf(stderr, "%s returned %d\n", #call, s_);                \
            return 1;                                                      \
        }                                                                  \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 4) return 2;
    const char *guid = argv[1];
    int cycles = atoi(argv[2]), steps = atoi(argv[3]);
    if (strcmp(F.getVersion(), "2.0") != 0 || strcmp(F.getTypesPlatform(), "default") != 0)
        return 3;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    for (int c = 0; c < cycles; c++) {
        fmi2Component m = F.instantiate("abi", fmi2CoSimulation, guid, "", &callbacks, fmi2False,
                                        c == 0 ? fmi2True : fmi2False);
        if (!m) { fprintf(stderr, "instantiate failed\n"); return 4; }
        CHECK(F.setupExperiment(m, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(F.enterInitializationMode(m));
        CHECK(F.exitInitializationMode(m));
        fmi2FMUstate state = NULL;
        for (int k = 0; k < steps; k++) {
            if (k == steps / 2) CHECK(F.getFMUstate(m, &state));
            CHECK(F.doStep(m, k * 0.005, 0.005, fmi2True));
        }
        if (state) {
            size_t size = 0;
            CHECK(F.serializedFMUstateSize(m, state, &size));
            fmi2Byte *bytes = malloc(size);
            CHECK(F.serializeFMUstate(m, state, bytes, size));
            fmi2FMUstate copy = NULL;
            CHECK(F.deSerializeFMUstate(m, bytes, size, &copy));
            CHECK(F.setFMUstate(m, copy));
            CHECK(F.freeFMUstate(m, &copy));
            free(bytes);
        }
        fmi2ValueReference vr = 0;
        fmi2Real x = 0.0;
        /* misuse: logged through the variadic logger, no crash */
        if (F.doStep(m, 99.0, 0.005, fmi2True) != fmi2Error) return 5;
        if (F.getReal(m, &vr, 1, NULL) != fmi2Error) return 6;
        (void)x;
        CHECK(F.terminate(m));
        F.freeInstance(m);  /* the saved state `state` is freed with its instance */
    }
    printf("ok cycles=%d errors_logged=%d\n", cycles, errors_logged);
    return errors_logged >= 2 * cycles ? 0 : 7;
}
