#include "fw_text.h"

void fw_text_init(fw_text_t *t, char *buf, size_t cap)
{
    t->buf = buf;
    t->cap = cap;
    t->len = 0u;
    if (cap > 0u) {
        buf[0] = '\0';
    }
}

static void fw_text_char(fw_text_t *t, char c)
{
    if (t->len + 1u < t->cap) {
        t->buf[t->len] = c;
        t->len += 1u;
        t->buf[t->len] = '\0';
    }
}

void fw_text_str(fw_text_t *t, const char *s)
{
    while (*s != '\0') {
        fw_text_char(t, *s);
        ++s;
    }
}

void fw_text_u32(fw_text_t *t, uint32_t v)
{
    char digits[10];
    size_t n = 0u;
    do {
        digits[n] = (char)('0' + (char)(v % 10u));
        n += 1u;
        v /= 10u;
    } while (v != 0u);
    while (n > 0u) {
        n -= 1u;
        fw_text_char(t, digits[n]);
    }
}

void fw_text_hex32(fw_text_t *t, uint32_t v)
{
    static const char hex[16] = {'0', '1', '2', '3', '4', '5', '6', '7', '8', '9', 'a', 'b', 'c', 'd', 'e', 'f'};
    int shift;
    for (shift = 28; shift >= 0; shift -= 4) {
        fw_text_char(t, hex[(v >> (uint32_t)shift) & 0xFu]);
    }
}

size_t fw_split_words(char *s, char **words, size_t max)
{
    size_t n = 0u;
    while (*s != '\0' && n < max) {
        while (*s == ' ') {
            *s = '\0';
            ++s;
        }
        if (*s == '\0') {
            break;
        }
        words[n] = s;
        n += 1u;
        while (*s != '\0' && *s != ' ') {
            ++s;
        }
    }
    return n;
}
