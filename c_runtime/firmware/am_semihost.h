/* am_semihost.h - ARM semihosting calls used by the processor-in-the-loop firmware
 * (hand-written). `bkpt 0xab` with the operation in r0 and its argument block in r1; QEMU serves
 * them with `-semihosting-config enable=on,target=native`. Host files are opened by name
 * (the PIL runner makes two named pipes, one per direction), so no UART driver is needed.
 * Only for the emulator: on a board without a debugger attached `bkpt` stops the core.
 */
#ifndef AM_SEMIHOST_H
#define AM_SEMIHOST_H

#ifdef __cplusplus
extern "C" {
#endif

#define AM_SEMIHOST_READ_BINARY 1  /* fopen mode "rb" */
#define AM_SEMIHOST_WRITE_BINARY 5 /* fopen mode "wb" */

/* A host file handle (>= 0), or -1. */
int am_semihost_open(const char *name, int mode);
/* Read or write exactly `size` bytes (looping over partial transfers); 0 on success, -1 on
 * end of file or error. */
int am_semihost_read(int handle, void *buffer, unsigned size);
int am_semihost_write(int handle, const void *buffer, unsigned size);
/* Stop the emulator with this exit status (SYS_EXIT_EXTENDED); does not return. */
void am_semihost_exit(int status) __attribute__((noreturn));

#ifdef __cplusplus
}
#endif

#endif /* AM_SEMIHOST_H */
