/* Resource: y is the integer written in resources/y.txt, read at initialization through the
 * resource location the importer passed (FMI 2.0: a file URI, FMI 3.0: a path). */
#include "strict.h"

int model_init(Model *m) {
    char path[1200];
    snprintf(path, sizeof path, "%sy.txt", m->resource);
    FILE *fp = fopen(path, "r");
    if (!fp) {
        say(m, 3, "cannot open the resource %s", path);
        return 3;
    }
    int value = 0;
    int got = fscanf(fp, "%d", &value);
    fclose(fp);
    if (got != 1) {
        say(m, 3, "the resource %s holds no integer", path);
        return 3;
    }
    I32(y) = value;
    return 0;
}
int model_substep(Model *m, double hs) { (void)m; (void)hs; return 0; }
int model_event(Model *m, bool *terminate) { (void)m; *terminate = false; return 0; }
void model_outputs(Model *m) { (void)m; }
