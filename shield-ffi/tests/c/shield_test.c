/*
 * The C test program of shield-ffi (issue #19), run by `cargo xtask ffi` on
 * the host (gcc -std=c99 -Wall -Wextra -Werror) and under QEMU on the
 * Cortex-M4F and Cortex-M3 boards, linked with the same static library.
 *
 * 1. The scenario: the table and the steps of `shield_scenario.h` (written
 *    by the xtask from shield-ffi/tests/scenario), one line per step. The
 *    xtask compares these lines with the Rust API's, exactly.
 * 2. Bad input: NULL pointers, an unloaded or copied handle, truncated and
 *    corrupted tables, wrong-length valuations, out-of-range states,
 *    actions and modes; each status code is checked.
 *
 * No libc: the platform provides `test_write` (host_main.c: stdout;
 * firmware/startup.c: semihosting), so the same code formats every line
 * on every platform.
 */
#include "shield.h"
#include "shield_scenario.h"

/* Writes the NUL-terminated `s` (platform glue). */
void test_write(const char *s);
/* Runs everything; returns the number of failed checks. */
int shield_test_run(void);

static unsigned passed;
static unsigned failed;

static void write_u32(uint32_t v) {
    char buf[11];
    int i = 10;
    buf[i] = '\0';
    do {
        buf[--i] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    test_write(&buf[i]);
}

static void write_i32(int32_t v) {
    if (v < 0) {
        test_write("-");
        /* -(v + 1) + 1 avoids overflowing on INT32_MIN. */
        write_u32((uint32_t)(-(v + 1)) + 1u);
    } else {
        write_u32((uint32_t)v);
    }
}

static void write_hex32(uint32_t v) {
    static const char digits[] = "0123456789abcdef";
    char buf[11];
    int i;
    buf[0] = '0';
    buf[1] = 'x';
    for (i = 0; i < 8; i++) {
        buf[2 + i] = digits[(v >> (28 - 4 * i)) & 0xfu];
    }
    buf[10] = '\0';
    test_write(buf);
}

static void check(int ok, const char *what, uint32_t got) {
    if (ok) {
        passed++;
        return;
    }
    failed++;
    test_write("FAIL: ");
    test_write(what);
    test_write(" (got ");
    write_u32(got);
    test_write(")\n");
}

#define CHECK_STATUS(call, want) \
    do { \
        ShieldStatus got_ = (call); \
        check(got_ == (ShieldStatus)(want), #call " == " #want, (uint32_t)got_); \
    } while (0)

static const char *verdict_name(ShieldVerdict v) {
    switch (v) {
    case SHIELD_VERDICT_SAFE:
        return "safe";
    case SHIELD_VERDICT_VIOLATED:
        return "violated";
    default:
        return "out-of-model";
    }
}

static void copy_bytes(uint8_t *dst, const uint8_t *src, uint32_t n) {
    uint32_t i;
    for (i = 0; i < n; i++) {
        dst[i] = src[i];
    }
}

/* Scratch handles and table copies: static, so the firmware's small stack
 * holds none of them. */
static ShieldHandle handle;
static ShieldHandle other;
static uint8_t table_copy[sizeof SCENARIO_TABLE + 1];

/* 1. The scenario: one line per step. */
static void run_scenario(void) {
    uint32_t i;
    ShieldStatus st = shield_load(SCENARIO_TABLE, sizeof SCENARIO_TABLE, &handle);
    check(st == SHIELD_STATUS_OK, "scenario table loads", (uint32_t)st);
    if (st != SHIELD_STATUS_OK) {
        return;
    }
    for (i = 0; i < SCENARIO_STEP_COUNT; i++) {
        const ScenarioStep *s = &SCENARIO_STEPS[i];
        ShieldStatus op = SHIELD_STATUS_OK;
        ShieldStatus fs;
        ShieldVerdict verdict = SHIELD_VERDICT_SAFE;
        uint32_t mask = 0;
        ShieldDecision d;
        uint32_t j;
        switch (s->op) {
        case SCENARIO_OP_OBSERVE_INDEX:
            op = shield_observe_index(&handle, s->arg);
            break;
        case SCENARIO_OP_OBSERVE_VALUATION:
            op = shield_observe_valuation(&handle, s->values, s->n);
            break;
        case SCENARIO_OP_RESET:
            op = shield_reset(&handle);
            break;
        case SCENARIO_OP_MODE:
            op = shield_set_mode(&handle, s->arg);
            break;
        default:
            break;
        }
        CHECK_STATUS(shield_verdict(&handle, &verdict), SHIELD_STATUS_OK);
        CHECK_STATUS(shield_allowed_mask(&handle, &mask), SHIELD_STATUS_OK);
        d.action = 99u;
        d.intervened = false;
        d.verdict = SHIELD_VERDICT_SAFE;
        fs = shield_filter(&handle, s->proposed, &d);
        check(d.verdict == verdict, "decision verdict == shield verdict", d.verdict);

        test_write("step ");
        write_u32(i);
        test_write(": ");
        switch (s->op) {
        case SCENARIO_OP_NONE:
            test_write("none");
            break;
        case SCENARIO_OP_OBSERVE_INDEX:
            test_write("observe_index ");
            write_u32(s->arg);
            break;
        case SCENARIO_OP_OBSERVE_VALUATION:
            test_write("observe_valuation n=");
            write_u32((uint32_t)s->n);
            for (j = 0; j < s->n; j++) {
                test_write(" ");
                write_i32(s->values[j]);
            }
            break;
        case SCENARIO_OP_RESET:
            test_write("reset");
            break;
        default:
            test_write("mode ");
            write_u32(s->arg);
            break;
        }
        test_write(" -> ");
        write_u32((uint32_t)op);
        test_write("; verdict ");
        test_write(verdict_name(verdict));
        test_write("; allowed ");
        write_hex32(mask);
        test_write("; filter ");
        write_u32(s->proposed);
        test_write(" -> ");
        write_u32(d.action);
        test_write(d.intervened ? " intervened; " : "; ");
        write_u32((uint32_t)fs);
        test_write("\n");
    }
}

/* 2. Bad input: every error code. */
static void run_bad_input(void) {
    const uint32_t len = (uint32_t)sizeof SCENARIO_TABLE;
    ShieldVerdict v = SHIELD_VERDICT_SAFE;
    ShieldDecision d;
    ShieldInfo info;
    uint32_t mask = 0;
    bool yes = true;
    int32_t values[SCENARIO_MAX_VALUES + 1];
    uint32_t i;
    const char *name;

    for (i = 0; i <= SCENARIO_MAX_VALUES; i++) {
        values[i] = 0;
    }

    /* NULL pointers. */
    CHECK_STATUS(shield_load(NULL, len, &handle), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_load(SCENARIO_TABLE, len, NULL), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_observe_index(NULL, 0), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_observe_valuation(NULL, values, 1), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_verdict(NULL, &v), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_filter(NULL, 0, &d), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_reset(NULL), SHIELD_STATUS_NULL_POINTER);

    /* A handle whose last load failed is not loaded. */
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_NOT_LOADED);
    CHECK_STATUS(shield_observe_index(&handle, 0), SHIELD_STATUS_NOT_LOADED);
    CHECK_STATUS(shield_allowed_mask(&handle, &mask), SHIELD_STATUS_NOT_LOADED);

    /* Truncated and corrupted tables. */
    CHECK_STATUS(shield_load(SCENARIO_TABLE, 0, &handle), SHIELD_STATUS_TABLE_TRUNCATED);
    CHECK_STATUS(shield_load(SCENARIO_TABLE, 10, &handle), SHIELD_STATUS_TABLE_TRUNCATED);
    CHECK_STATUS(shield_load(SCENARIO_TABLE, len - 1u, &handle), SHIELD_STATUS_TABLE_TRUNCATED);
    copy_bytes(table_copy, SCENARIO_TABLE, len);
    table_copy[len] = 0;
    CHECK_STATUS(shield_load(table_copy, len + 1u, &handle), SHIELD_STATUS_TABLE_TRAILING_BYTES);
    CHECK_STATUS(shield_load(table_copy, len, &handle), SHIELD_STATUS_OK);
    table_copy[0] ^= 1u;
    CHECK_STATUS(shield_load(table_copy, len, &handle), SHIELD_STATUS_TABLE_BAD_MAGIC);
    table_copy[0] ^= 1u;
    table_copy[9] ^= 1u;
    CHECK_STATUS(shield_load(table_copy, len, &handle), SHIELD_STATUS_TABLE_HEADER_CRC);
    table_copy[9] ^= 1u;
    table_copy[len / 2u + 16u] ^= 0x20u;
    CHECK_STATUS(shield_load(table_copy, len, &handle), SHIELD_STATUS_TABLE_BODY_CRC);
    CHECK_STATUS(shield_reset(&handle), SHIELD_STATUS_NOT_LOADED);
    /* A signed header (valid CRC) claiming a 0xffffffe0-byte body, 64 bytes
     * in all: the table length wraps to 64 on a 32-bit target; truncated,
     * no panic. */
    CHECK_STATUS(shield_load(SCENARIO_HUGE_BODY_TABLE, sizeof SCENARIO_HUGE_BODY_TABLE, &handle),
                 SHIELD_STATUS_TABLE_TRUNCATED);

    /* A loaded handle. */
    CHECK_STATUS(shield_load(SCENARIO_TABLE, len, &handle), SHIELD_STATUS_OK);
    CHECK_STATUS(shield_info(&handle, &info), SHIELD_STATUS_OK);
    check(info.num_states == SCENARIO_NUM_STATES, "info.num_states", info.num_states);
    check(info.num_actions == SCENARIO_NUM_ACTIONS, "info.num_actions", info.num_actions);
    check(info.num_variables == SCENARIO_NUM_VARIABLES, "info.num_variables", info.num_variables);
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_OK);
    check(v == SHIELD_VERDICT_OUT_OF_MODEL, "nothing observed: out of model", v);

    /* NULL out pointers on a loaded handle. */
    CHECK_STATUS(shield_verdict(&handle, NULL), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_filter(&handle, 0, NULL), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_allowed_mask(&handle, NULL), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_allowed(&handle, 0, NULL), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_info(&handle, NULL), SHIELD_STATUS_NULL_POINTER);

    /* Out-of-range state: out of the model, sticky until reset. */
    CHECK_STATUS(shield_observe_index(&handle, SCENARIO_NUM_STATES), SHIELD_STATUS_STATE_OUT_OF_RANGE);
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_OK);
    check(v == SHIELD_VERDICT_OUT_OF_MODEL, "state out of range: out of model", v);
    CHECK_STATUS(shield_observe_index(&handle, 0), SHIELD_STATUS_OK);
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_OK);
    check(v == SHIELD_VERDICT_OUT_OF_MODEL, "out of model is sticky", v);
    CHECK_STATUS(shield_allowed_mask(&handle, &mask), SHIELD_STATUS_OK);
    check(mask == 0u, "nothing allowed out of the model", mask);
    CHECK_STATUS(shield_reset(&handle), SHIELD_STATUS_OK);

    /* Valuations of the wrong length, NULL, out of range. */
    CHECK_STATUS(shield_observe_valuation(&handle, values, SCENARIO_NUM_VARIABLES + 1u),
                 SHIELD_STATUS_VALUATION_LENGTH);
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_OK);
    check(v == SHIELD_VERDICT_OUT_OF_MODEL, "wrong length: out of model", v);
    CHECK_STATUS(shield_reset(&handle), SHIELD_STATUS_OK);
    CHECK_STATUS(shield_observe_valuation(&handle, values, 0), SHIELD_STATUS_VALUATION_LENGTH);
    CHECK_STATUS(shield_reset(&handle), SHIELD_STATUS_OK);
    CHECK_STATUS(shield_observe_valuation(&handle, NULL, SCENARIO_NUM_VARIABLES), SHIELD_STATUS_NULL_POINTER);
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_OK);
    check(v == SHIELD_VERDICT_OUT_OF_MODEL, "NULL valuation: out of model", v);
    CHECK_STATUS(shield_reset(&handle), SHIELD_STATUS_OK);
    values[0] = INT32_MAX;
    CHECK_STATUS(shield_observe_valuation(&handle, values, SCENARIO_NUM_VARIABLES),
                 SHIELD_STATUS_UNKNOWN_VALUATION);
    CHECK_STATUS(shield_verdict(&handle, &v), SHIELD_STATUS_OK);
    check(v == SHIELD_VERDICT_OUT_OF_MODEL, "value out of range: out of model", v);
    CHECK_STATUS(shield_reset(&handle), SHIELD_STATUS_OK);

    /* Out-of-range actions and modes. */
    CHECK_STATUS(shield_observe_index(&handle, 0), SHIELD_STATUS_OK);
    CHECK_STATUS(shield_allowed(&handle, SCENARIO_NUM_ACTIONS, &yes), SHIELD_STATUS_ACTION_OUT_OF_RANGE);
    check(!yes, "an action out of range is not allowed", yes);
    d.action = 99u;
    CHECK_STATUS(shield_filter(&handle, SCENARIO_NUM_ACTIONS, &d), SHIELD_STATUS_ACTION_OUT_OF_RANGE);
    check(d.action < SCENARIO_NUM_ACTIONS && d.intervened, "a proposal out of range is replaced", d.action);
    CHECK_STATUS(shield_filter(&handle, 0xffffffffu, &d), SHIELD_STATUS_ACTION_OUT_OF_RANGE);
    check(d.action < SCENARIO_NUM_ACTIONS, "0xffffffff is replaced", d.action);
    CHECK_STATUS(shield_set_mode(&handle, 2), SHIELD_STATUS_INVALID_MODE);
    CHECK_STATUS(shield_set_mode(&handle, SHIELD_MODE_MONITOR_ONLY), SHIELD_STATUS_OK);
    CHECK_STATUS(shield_set_mode(&handle, SHIELD_MODE_ENFORCE), SHIELD_STATUS_OK);

    /* A copied handle is refused; the original keeps working. */
    copy_bytes((uint8_t *)&other, (const uint8_t *)&handle, (uint32_t)sizeof handle);
    CHECK_STATUS(shield_observe_index(&other, 0), SHIELD_STATUS_HANDLE_MOVED);
    CHECK_STATUS(shield_verdict(&other, &v), SHIELD_STATUS_HANDLE_MOVED);
    CHECK_STATUS(shield_observe_index(&handle, 0), SHIELD_STATUS_OK);

    /* Table bytes inside the handle's own storage. */
    CHECK_STATUS(shield_load((const uint8_t *)&other, 64, &other), SHIELD_STATUS_OVERLAP);

    /* Status names: every code has one, never NULL. */
    name = shield_status_name(SHIELD_STATUS_TABLE_BODY_CRC);
    check(name != NULL && name[0] == 'b', "shield_status_name(TABLE_BODY_CRC)", 0);
    name = shield_status_name(12345u);
    check(name != NULL && name[0] == 'u', "shield_status_name(12345) = unknown status", 0);
    check(SHIELD_HANDLE_SIZE == sizeof(ShieldHandle), "sizeof(ShieldHandle) == SHIELD_HANDLE_SIZE",
          (uint32_t)sizeof(ShieldHandle));
}

int shield_test_run(void) {
    run_scenario();
    run_bad_input();
    test_write("shield_test: ");
    write_u32(passed);
    test_write(" passed, ");
    write_u32(failed);
    test_write(" failed\n");
    return (int)failed;
}
