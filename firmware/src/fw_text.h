/* Text output for the test images without printf: build a line in a caller's buffer, then sh_write0 it. */
#ifndef FW_TEXT_H
#define FW_TEXT_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    char *buf;
    size_t cap; /* bytes in buf, including the terminating NUL */
    size_t len;
} fw_text_t;

void fw_text_init(fw_text_t *t, char *buf, size_t cap);
/* Append; text that does not fit is dropped (the line is cut, never overrun). */
void fw_text_str(fw_text_t *t, const char *s);
void fw_text_u32(fw_text_t *t, uint32_t v);
void fw_text_hex32(fw_text_t *t, uint32_t v);
/* Split a command line in place at spaces into at most max words; returns the number of words. */
size_t fw_split_words(char *s, char **words, size_t max);

#endif /* FW_TEXT_H */
