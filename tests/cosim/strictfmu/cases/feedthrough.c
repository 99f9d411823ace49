/* Feedthrough: every output is the input of the same type (VARS[].copy_of), arrays included (strings and binaries too). */
#include "strict.h"

int model_init(Model *m) { (void)m; return 0; }
int model_substep(Model *m, double hs) { (void)m; (void)hs; return 0; }
int model_event(Model *m, bool *terminate) { (void)m; *terminate = false; return 0; }
void model_outputs(Model *m) {
    for (int i = 0; i < NVARS; i++) {
        const VarInfo *o = &VARS[i];
        if (o->copy_of < 0) continue;
        const VarInfo *in = &VARS[o->copy_of];
        for (int j = 0; j < o->size; j++) m->v[o->offset + j] = m->v[in->offset + j];
        memcpy(m->str[o->offset], m->str[in->offset], STR_LEN);
        memcpy(m->bin[o->offset], m->bin[in->offset], BIN_LEN);
        m->bin_len[o->offset] = m->bin_len[in->offset];
    }
}
