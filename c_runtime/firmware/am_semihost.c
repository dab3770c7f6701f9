/* am_semihost.c - see am_semihost.h (hand-written). */
#include "am_semihost.h"

#include <stdint.h>

#define SYS_OPEN 0x01
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define SYS_EXIT 0x18
#define SYS_EXIT_EXTENDED 0x20
#define ADP_STOPPED_APPLICATION_EXIT 0x20026

static int call(int operation, void *block)
{
    register int r0 __asm__("r0") = operation;
    register void *r1 __asm__("r1") = block;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static unsigned length(const char *s)
{
    unsigned n = 0;
    while (s[n] != '\0') {
        ++n;
    }
    return n;
}

int am_semihost_open(const char *name, int mode)
{
    uintptr_t block[3];
    block[0] = (uintptr_t)name;
    block[1] = (uintptr_t)mode;
    block[2] = length(name);
    return call(SYS_OPEN, block);
}

/* SYS_READ or SYS_WRITE of all `size` bytes at p (each call returns the bytes NOT transferred) */
static int transfer(int operation, int handle, uintptr_t p, unsigned size)
{
    while (size > 0) {
        uintptr_t block[3];
        int left;
        block[0] = (uintptr_t)handle;
        block[1] = p;
        block[2] = size;
        left = call(operation, block);
        if (left < 0 || (unsigned)left >= size) {
            return -1;
        }
        p += size - (unsigned)left;
        size = (unsigned)left;
    }
    return 0;
}

int am_semihost_read(int handle, void *buffer, unsigned size)
{
    return transfer(SYS_READ, handle, (uintptr_t)buffer, size);
}

int am_semihost_write(int handle, const void *buffer, unsigned size)
{
    return transfer(SYS_WRITE, handle, (uintptr_t)buffer, size);
}

void am_semihost_exit(int status)
{
    uintptr_t block[2];
    block[0] = ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uintptr_t)status;
    (void)call(SYS_EXIT_EXTENDED, block);
    for (;;) { /* not reached under QEMU */
    }
}
