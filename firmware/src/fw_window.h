/* Instruction-count windows for measurement under QEMU (firmware/qemu/insn_window.c).
 *
 * fw_window_open() and fw_window_close() do nothing; the TCG plugin counts the instructions executed from
 * the first to the second. They are out of line so that their addresses exist (the PIL runner takes them
 * from the ELF symbol table), and cost a few instructions per window, which fw_window_calibrate() measures
 * with an empty window so the report can subtract it. On real hardware they are harmless. */
#ifndef FW_WINDOW_H
#define FW_WINDOW_H

void fw_window_open(void);
void fw_window_close(void);

/* One empty window: its count is the fixed cost of a window, to subtract from the others. */
void fw_window_calibrate(void);

#endif /* FW_WINDOW_H */
