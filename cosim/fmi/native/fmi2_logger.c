/* The FMI 2.0 logger the master hands its FMUs: formats the variadic message and passes the
 * text to one fixed callback (ctypes cannot receive C varargs). Owned by cosim alone: fmpy's own
 * proxy keeps one process-wide target that fmpy.simulate_fmu re-points and then frees. */
#include <stdarg.h>
#include <stdio.h>

typedef void (*cosim_text_logger)(void *env, const char *name, int status, const char *category,
                                  const char *message);

static cosim_text_logger s_target = NULL;

void cosim_fmi2_set_target(cosim_text_logger target) { s_target = target; }

void cosim_fmi2_logger(void *env, const char *name, int status, const char *category,
                       const char *format, ...)
{
    char text[4096];
    va_list args;
    if (s_target == NULL) return;
    va_start(args, format);
    if (format == NULL) text[0] = '\0';
    else vsnprintf(text, sizeof text, format, args);
    va_end(args);
    s_target(env, name, status, category, text);
}
