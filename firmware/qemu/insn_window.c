/* QEMU TCG plugin: count the guest instructions executed between two marker addresses.
 *
 *   qemu-system-arm ... -plugin build/fw/insn_window.so,open=0x1a4,close=0x1a8,out=windows.txt
 *
 * Every instruction adds one to a counter (an inline TCG op, no call); the first instruction of the
 * `open` marker function snapshots the counter and the first instruction of `close` writes the difference
 * to `out`, one line per window, in execution order. Open and close see the same ordering of snapshot and
 * increment, so the difference is exactly the instructions executed from `open` up to `close`, including
 * any exception handler that ran in between. The guest calibrates the fixed cost of the two calls with an
 * empty window.
 *
 * This is an instruction count, not a cycle count: QEMU models no pipeline, wait states or FPU latency.
 *
 * Built against the plugin ABI of QEMU 7.2 (QEMU_PLUGIN_VERSION 1). Debian ships QEMU with plugin support
 * but without its header, so the few declarations used are written out here from the documented API. */
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define QEMU_PLUGIN_EXPORT __attribute__((visibility("default")))

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t; /* not used: opaque here */
struct qemu_plugin_tb;
struct qemu_plugin_insn;

enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };

typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn, qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op, void *ptr,
                                                uint64_t imm);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);

QEMU_PLUGIN_EXPORT int qemu_plugin_version = 1;
QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv);

static uint64_t insn_count;  /* instructions executed so far (one vCPU) */
static uint64_t open_count;  /* insn_count when the window opened */
static bool window_open;
static uint64_t open_addr, close_addr;
static FILE *out;
static uint64_t unmatched_close; /* close without open: a misuse the report must show */

static void on_open(unsigned int vcpu_index, void *userdata)
{
    (void)vcpu_index;
    (void)userdata;
    open_count = insn_count;
    window_open = true;
}

static void on_close(unsigned int vcpu_index, void *userdata)
{
    (void)vcpu_index;
    (void)userdata;
    if (!window_open) {
        unmatched_close += 1u;
        return;
    }
    fprintf(out, "%" PRIu64 "\n", insn_count - open_count);
    window_open = false;
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    size_t i, n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &insn_count, 1);
        if (pc == open_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_open, QEMU_PLUGIN_CB_NO_REGS, NULL);
        } else if (pc == close_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_close, QEMU_PLUGIN_CB_NO_REGS, NULL);
        }
    }
}

static void on_exit_cb(qemu_plugin_id_t id, void *userdata)
{
    (void)id;
    (void)userdata;
    fprintf(out, "# total %" PRIu64 " unmatched_close %" PRIu64 " open_at_exit %d\n", insn_count, unmatched_close,
            window_open ? 1 : 0);
    fclose(out);
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    const char *path = NULL;
    int i;
    (void)info;
    for (i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "open=", 5) == 0) {
            open_addr = strtoull(argv[i] + 5, NULL, 0);
        } else if (strncmp(argv[i], "close=", 6) == 0) {
            close_addr = strtoull(argv[i] + 6, NULL, 0);
        } else if (strncmp(argv[i], "out=", 4) == 0) {
            path = argv[i] + 4;
        } else {
            fprintf(stderr, "insn_window: unknown argument %s\n", argv[i]);
            return -1;
        }
    }
    if (path == NULL || open_addr == 0u || close_addr == 0u || open_addr == close_addr) {
        fprintf(stderr, "insn_window: need open=ADDR,close=ADDR,out=PATH (distinct, non-zero addresses)\n");
        return -1;
    }
    out = fopen(path, "w");
    if (out == NULL) {
        fprintf(stderr, "insn_window: cannot write %s\n", path);
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, on_exit_cb, NULL);
    return 0;
}
