/* The host platform of the C test program: output on stdout, the number
 * of failed checks as the exit status (capped at 255 by the OS). */
#include <stdio.h>

void test_write(const char *s);
int shield_test_run(void);

void test_write(const char *s) {
    fputs(s, stdout);
}

int main(void) {
    int failed = shield_test_run();
    fflush(stdout);
    return failed == 0 ? 0 : 1;
}
