/* The variadic fmi2CallbackLogger, which stable Rust cannot define. It formats the message with
 * vsnprintf and hands it to a non-variadic sink. The component environment the importer passes to
 * fmi2Instantiate points to a struct whose first member is that sink (see logger.rs: LogEnv).
 * The FMU crates' test support (fmu/fmi-testing, its Log) compiles this same file. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*harpoon_bench_log_sink)(void *env, const char *instance, int status,
                                       const char *category, const char *message);

typedef struct {
    harpoon_bench_log_sink sink;
} harpoon_bench_log_env;

void harpoon_bench_fmi2_logger(void *env, const char *instance, int status, const char *category,
                               const char *message, ...) {
    char small[1024];
    char *text = small;
    int n;
    va_list args;
    if (env == NULL) return;
    if (message == NULL) message = "";
    va_start(args, message);
    n = vsnprintf(small, sizeof small, message, args);
    va_end(args);
    if (n < 0) {
        text = (char *)message; /* unformattable: pass the raw format string */
    } else if ((size_t)n >= sizeof small) {
        char *big = (char *)malloc((size_t)n + 1);
        if (big != NULL) {
            va_start(args, message);
            vsnprintf(big, (size_t)n + 1, message, args);
            va_end(args);
            text = big;
        }
    }
    ((harpoon_bench_log_env *)env)->sink(env, instance, status, category, text);
    if (text != small && text != message) free(text);
}

void *harpoon_bench_fmi2_calloc(size_t n, size_t size) { return calloc(n, size); }

void harpoon_bench_fmi2_free(void *p) { free(p); }
