/* m4_main.c -- minimal firmware image for measuring the export on a Cortex-M4F.
 *
 * One controller in .bss, init once, step in a loop on volatile inputs (so nothing is
 * optimised away).  Linked with newlib (nosys.specs); arm-none-eabi-size of the ELF
 * gives flash (text + data) and static RAM (data + bss) of controller + libm.
 */
#include QS_HEADER

#define QS_CAT2(a, b) a##b
#define QS_CAT(a, b) QS_CAT2(a, b)
#define QS(name) QS_CAT(QS_PREFIX, name)

static QS(_ctrl_t) ctrl;
volatile QS(_real) in_state[13];
volatile QS(_real) in_ref[3];
volatile QS(_real) out_w[4];
volatile int out_rc;

int main(void) {
  QS(_real) x[13], r[3], w[4];
  int i;
  QS(_ctrl_init)(&ctrl);
  for (;;) {
    for (i = 0; i < 13; ++i) x[i] = in_state[i];
    for (i = 0; i < 3; ++i) r[i] = in_ref[i];
    out_rc = QS(_ctrl_step)(&ctrl, x, r, w);
    for (i = 0; i < 4; ++i) out_w[i] = w[i];
  }
}
