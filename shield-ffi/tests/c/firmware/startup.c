/*
 * The bare-metal platform of the C test program on the QEMU MPS2 boards
 * (AN386: Cortex-M4F, AN385: Cortex-M3): vector table, reset handler
 * (.data copy, .bss zeroing, FPU on for the hard-float build), output and
 * exit through Arm semihosting (QEMU: -semihosting-config
 * enable=on,target=native). No C library is linked.
 */
#include <stdint.h>

void test_write(const char *s);
int shield_test_run(void);
void reset_handler(void);
void fault_handler(void);

extern uint32_t __stack_top;
extern uint32_t __data_start;
extern uint32_t __data_end;
extern const uint32_t __data_load;
extern uint32_t __bss_start;
extern uint32_t __bss_end;

/* Semihosting operations and exit reasons (Arm semihosting 2.0). */
#define SYS_OPEN 0x01
#define SYS_WRITE 0x05
#define SYS_EXIT 0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026
#define ADP_STOPPED_RUN_TIME_ERROR 0x20023

static uint32_t semihost(uint32_t op, const void *arg) {
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

/* The host's stdout: ":tt" opened for writing (mode 4), as QEMU with
 * target=native maps it (SYS_WRITE0 would go to QEMU's stderr). */
static uint32_t stdout_handle;
static int stdout_open;

void test_write(const char *s) {
    uint32_t len = 0;
    uint32_t block[3];
    if (!stdout_open) {
        static const char tt[] = ":tt";
        uint32_t open_block[3];
        open_block[0] = (uint32_t)(uintptr_t)tt;
        open_block[1] = 4u;
        open_block[2] = 3u;
        stdout_handle = semihost(SYS_OPEN, open_block);
        stdout_open = 1;
    }
    while (s[len] != '\0') {
        len++;
    }
    block[0] = stdout_handle;
    block[1] = (uint32_t)(uintptr_t)s;
    block[2] = len;
    (void)semihost(SYS_WRITE, block);
}

/* Ends the QEMU run: exit status 0 on success, 1 otherwise. */
static void semihost_exit(int ok) {
    (void)semihost(SYS_EXIT,
                   (const void *)(uintptr_t)(ok ? ADP_STOPPED_APPLICATION_EXIT
                                                : ADP_STOPPED_RUN_TIME_ERROR));
    for (;;) {
    }
}

void fault_handler(void) {
    test_write("fault: exception taken\n");
    semihost_exit(0 != 0);
}

void reset_handler(void) {
    uint32_t *dst = &__data_start;
    const uint32_t *src = &__data_load;
    while (dst < &__data_end) {
        *dst++ = *src++;
    }
    for (dst = &__bss_start; dst < &__bss_end; dst++) {
        *dst = 0;
    }
#if defined(__ARM_FP)
    /* CPACR: full access to CP10 and CP11 (the FPU) before any FP code. */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    semihost_exit(shield_test_run() == 0);
}

typedef void (*vector_t)(void);

/* Initial stack pointer, reset, then NMI, HardFault, MemManage, BusFault,
 * UsageFault: every fault ends the run with a failure. */
__attribute__((section(".vectors"), used)) const vector_t vector_table[16] = {
    (vector_t)&__stack_top,
    reset_handler,
    fault_handler,
    fault_handler,
    fault_handler,
    fault_handler,
    fault_handler,
    0,
    0,
    0,
    0,
    fault_handler,
    fault_handler,
    0,
    fault_handler,
    fault_handler,
};
