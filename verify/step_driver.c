/* Host driver of one generated axis: input records (y, z_cmd, adapt) on stdin, one step per record.
 * Compiled with -DHEADER="\"<prefix>.h\"" -DPFX=<prefix>. With -DSTEP_DRIVER_WRITE_OUTPUTS each step's u and
 * status go to stdout (back-to-back tests); without, the statuses are folded into the exit code, so that an
 * instruction count (bench/bench_codegen.py) measures the step and not the I/O. */
#include <stdio.h>
#include <stdint.h>
#include HEADER
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define F(x) CAT(PFX, x)
int main(void)
{
    static F(_t) ctl;
    F(_in_t) in;
    F(_out_t) out;
    int32_t adapt;
#ifndef STEP_DRIVER_WRITE_OUTPUTS
    uint32_t acc = 0u;
#endif
    F(_init)(&ctl);
    while (fread(in.y, sizeof in.y, 1, stdin) == 1 && fread(in.z_cmd, sizeof in.z_cmd, 1, stdin) == 1 &&
           fread(&adapt, sizeof adapt, 1, stdin) == 1) {
        in.adapt = (adapt != 0);
        F(_step)(&ctl, &in, &out);
#ifdef STEP_DRIVER_WRITE_OUTPUTS
        if (fwrite(out.u, sizeof out.u, 1, stdout) != 1 || fwrite(&out.status, sizeof out.status, 1, stdout) != 1) {
            return 1;
        }
#else
        acc ^= out.status;
#endif
    }
#ifdef STEP_DRIVER_WRITE_OUTPUTS
    return 0;
#else
    return (int)(acc & 0x80000000u);
#endif
}
