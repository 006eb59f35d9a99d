/*
 * Random-bytes fuzz harness of harpoon_link (no libFuzzer: clang is not on the development
 * machine). Meant to be built with -fsanitize=address,undefined -fno-sanitize-recover=all, so
 * any out-of-bounds read, overflow or other undefined behaviour aborts with a report.
 *
 *   fuzz SEED ITERATIONS SECONDS
 *
 * Runs ITERATIONS inputs or SECONDS of CPU time, whichever ends first. Every input sits in a
 * heap block of exactly its length (so a read one past the end is caught), and is one of:
 * random bytes of random length; a valid frame of a random type and random fields; such a
 * frame mutated (bit flips, byte writes, truncation, extension, a new length field) with its
 * CRC recomputed or not. Each input is decoded and filtered with these oracles:
 *   - a valid frame decodes, to its own fields;
 *   - anything that decodes re-encodes to the same bytes (status reserved bytes aside), has a
 *     known type, a finite command, a known stop reason or state;
 *   - decode's CRC verdict agrees with a bit-by-bit CRC-32 written independently here;
 *   - the filter's verdict agrees with a reference model of the sequence rule (64-bit
 *     arithmetic) and its counters add up;
 *   - a robot fed every input (with random clock steps) calls the motor with a command only
 *     while flying, fires the gear at most once per release, and keeps its state in range.
 * Exit 0 and a summary line when no oracle failed.
 */
#include "../harpoon_link.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static uint64_t rng_state;

static uint64_t next_u64(void)
{
    /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}

static uint32_t below(uint32_t n)
{
    return n == 0u ? 0u : (uint32_t)(next_u64() % n);
}

static unsigned long failures;

#define ORACLE(cond, ...)                                                                          \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            failures++;                                                                            \
            if (failures < 20u) {                                                                  \
                printf("FAIL %s:%d: ", __FILE__, __LINE__);                                        \
                printf(__VA_ARGS__);                                                               \
                printf("\n");                                                                      \
            }                                                                                      \
        }                                                                                          \
    } while (0)

static uint32_t reference_crc(const uint8_t *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    size_t i;
    int k;
    for (i = 0; i < n; i++) {
        c ^= p[i];
        for (k = 0; k < 8; k++) {
            c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
        }
    }
    return ~c;
}

static float random_float(void)
{
    uint32_t u;
    float f;
    switch (below(4u)) {
    case 0:
        u = (uint32_t)next_u64(); /* any bits: NaN and infinities too */
        break;
    case 1:
        u = 0x7f800000u | (below(2u) ? 0u : (uint32_t)next_u64() & 0x7fffffu); /* inf or NaN */
        u |= below(2u) ? 0x80000000u : 0u;
        break;
    default:
        u = (uint32_t)next_u64() & 0x7f7fffffu; /* finite */
        break;
    }
    memcpy(&f, &u, sizeof f);
    return f;
}

static uint32_t float_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static const uint8_t types[9] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x81, 0x82};

static void random_frame(harpoon_link_frame *f)
{
    unsigned i;
    memset(f, 0, sizeof *f);
    f->type = types[below(9u)];
    f->seq = below(4u) == 0u ? (uint32_t)next_u64() : below(64u);
    f->timestamp_us = next_u64();
    for (i = 0; i < 3u; i++) {
        uint32_t u = (uint32_t)next_u64() & 0x7f7fffffu;
        memcpy(&f->omega_cmd[i], &u, sizeof u);
    }
    f->stop_reason = (uint8_t)below(5u);
    f->status.state = (uint8_t)below(4u);
    f->status.flags = (uint8_t)next_u64();
    f->status.last_accepted_seq = (uint32_t)next_u64();
    f->status.theta = random_float();
    f->status.theta_dot = random_float();
    f->status.tau = random_float();
    f->status.rx_accepted = (uint32_t)next_u64();
    f->status.rx_rejected = (uint32_t)next_u64();
    f->ping_seq = (uint32_t)next_u64();
    f->ping_timestamp_us = next_u64();
}

static int same_fields(const harpoon_link_frame *a, const harpoon_link_frame *b)
{
    if (a->type != b->type || a->seq != b->seq || a->timestamp_us != b->timestamp_us) {
        return 0;
    }
    switch (a->type) {
    case HARPOON_LINK_COMMAND:
        return float_bits(a->omega_cmd[0]) == float_bits(b->omega_cmd[0]) &&
               float_bits(a->omega_cmd[1]) == float_bits(b->omega_cmd[1]) &&
               float_bits(a->omega_cmd[2]) == float_bits(b->omega_cmd[2]);
    case HARPOON_LINK_STOP:
        return a->stop_reason == b->stop_reason;
    case HARPOON_LINK_STATUS:
        return a->status.state == b->status.state && a->status.flags == b->status.flags &&
               a->status.last_accepted_seq == b->status.last_accepted_seq &&
               float_bits(a->status.theta) == float_bits(b->status.theta) &&
               float_bits(a->status.theta_dot) == float_bits(b->status.theta_dot) &&
               float_bits(a->status.tau) == float_bits(b->status.tau) &&
               a->status.rx_accepted == b->status.rx_accepted &&
               a->status.rx_rejected == b->status.rx_rejected;
    case HARPOON_LINK_PONG:
        return a->ping_seq == b->ping_seq && a->ping_timestamp_us == b->ping_timestamp_us;
    default:
        return 1;
    }
}

static void fix_crc(uint8_t *p, size_t n)
{
    uint32_t c;
    if (n < 4u) {
        return;
    }
    c = reference_crc(p, n - 4u);
    p[n - 4u] = (uint8_t)c;
    p[n - 3u] = (uint8_t)(c >> 8);
    p[n - 2u] = (uint8_t)(c >> 16);
    p[n - 1u] = (uint8_t)(c >> 24);
}

/* ---- the robot under fuzz --------------------------------------------------------------- */

typedef struct {
    harpoon_link *link;
    unsigned long sends;
    unsigned long fires_this_release;
    unsigned long motor_nonzero_not_flying;
} robot;

static void on_send(void *user, const uint8_t *bytes, size_t len)
{
    robot *r = (robot *)user;
    harpoon_link_frame f;
    ORACLE(harpoon_link_decode(bytes, len, &f) == HARPOON_LINK_OK &&
               (f.type == HARPOON_LINK_STATUS || f.type == HARPOON_LINK_PONG),
           "robot sent an invalid status or pong frame");
    r->sends++;
}

static void on_motor(void *user, const float w[3])
{
    robot *r = (robot *)user;
    int zero = w[0] == 0.0f && w[1] == 0.0f && w[2] == 0.0f;
    if (!zero && harpoon_link_get_state(r->link) != HARPOON_LINK_FLYING) {
        r->motor_nonzero_not_flying++;
    }
    ORACLE((float_bits(w[0]) & 0x7f800000u) != 0x7f800000u &&
               (float_bits(w[1]) & 0x7f800000u) != 0x7f800000u &&
               (float_bits(w[2]) & 0x7f800000u) != 0x7f800000u,
           "non-finite command reached the motor");
}

static void on_release(void *user) { ((robot *)user)->fires_this_release = 0; }

static void on_fire(void *user)
{
    robot *r = (robot *)user;
    r->fires_this_release++;
    ORACLE(r->fires_this_release == 1u, "gear fired twice in one release");
}

int main(int argc, char **argv)
{
    unsigned long iterations, i, decoded = 0, accepted = 0, kinds[3] = {0, 0, 0};
    double seconds;
    clock_t start = clock();
    harpoon_link_filter filter;
    int ref_has_last = 0;
    uint32_t ref_last = 0;
    harpoon_link link;
    robot r;
    harpoon_link_callbacks cb;
    uint64_t now = 0;
    if (argc != 4) {
        fprintf(stderr, "usage: %s SEED ITERATIONS SECONDS\n", argv[0]);
        return 2;
    }
    rng_state = strtoull(argv[1], NULL, 10) * 0x9E3779B97F4A7C15ull + 1u;
    iterations = strtoul(argv[2], NULL, 10);
    seconds = strtod(argv[3], NULL);
    harpoon_link_filter_init(&filter);
    memset(&cb, 0, sizeof cb);
    cb.send = on_send;
    cb.motor = on_motor;
    cb.release = on_release;
    cb.fire = on_fire;
    memset(&r, 0, sizeof r);
    r.link = &link;
    harpoon_link_init(&link, NULL, &cb, &r, now);

    for (i = 0; i < iterations; i++) {
        uint8_t tmp[256];
        size_t len = 0;
        uint8_t *buf;
        harpoon_link_frame src, out;
        harpoon_link_result res;
        harpoon_link_verdict v;
        int valid = 0;
        unsigned kind = below(3u);
        if ((i & 1023u) == 0u && (double)(clock() - start) / CLOCKS_PER_SEC > seconds) {
            break;
        }
        kinds[kind]++;
        random_frame(&src);
        if (kind == 0u) {
            size_t k;
            len = below(2u) ? below(80u) : 24u + below(40u);
            for (k = 0; k < len; k++) {
                tmp[k] = (uint8_t)next_u64();
            }
            if (len >= 6u && below(2u)) { /* a plausible header, so later checks are reached */
                memcpy(tmp, "HRPN", 4);
                tmp[4] = 1;
                tmp[5] = types[below(9u)];
                if (len >= 24u) {
                    tmp[6] = (uint8_t)(len - 24u);
                    tmp[7] = 0;
                    if (below(2u)) {
                        fix_crc(tmp, len);
                    }
                }
            }
        } else {
            int ok = harpoon_link_encode(&src, tmp, sizeof tmp, &len) == HARPOON_LINK_OK;
            int is_command_nan = src.type == HARPOON_LINK_COMMAND && !ok;
            ORACLE(ok || is_command_nan, "valid frame did not encode");
            ORACLE(len >= 24u && len <= HARPOON_LINK_MAX_FRAME, "encoded length %lu", (unsigned long)len);
            valid = kind == 2u;
            if (kind == 1u) {
                unsigned m, nm = 1u + below(4u);
                for (m = 0; m < nm; m++) {
                    switch (below(6u)) {
                    case 0:
                        tmp[below((uint32_t)len)] ^= (uint8_t)(1u << below(8u));
                        break;
                    case 1:
                        tmp[below((uint32_t)len)] = (uint8_t)next_u64();
                        break;
                    case 2:
                        len = below((uint32_t)len + 1u);
                        break;
                    case 3:
                        if (len < sizeof tmp - 8u) {
                            unsigned e, ne = 1u + below(8u);
                            for (e = 0; e < ne; e++) {
                                tmp[len++] = (uint8_t)next_u64();
                            }
                        }
                        break;
                    case 4:
                        if (len >= 8u) {
                            tmp[6] = (uint8_t)next_u64();
                            tmp[7] = below(4u) ? 0u : (uint8_t)next_u64();
                        }
                        break;
                    default:
                        if (len >= 6u) {
                            tmp[5] = (uint8_t)next_u64();
                        }
                        break;
                    }
                }
                if (below(2u)) {
                    fix_crc(tmp, len);
                }
            }
        }
        /* Exactly `len` bytes on the heap (NULL for an empty datagram half of the time). */
        buf = (len == 0u && below(2u)) ? NULL : (uint8_t *)malloc(len == 0u ? 1u : len);
        if (buf != NULL && len > 0u) {
            memcpy(buf, tmp, len);
        }
        res = harpoon_link_decode(buf, len, &out);
        if (valid) {
            ORACLE(res == HARPOON_LINK_OK && same_fields(&src, &out), "valid frame: %d", (int)res);
        }
        if (len >= 24u && buf != NULL && res != HARPOON_LINK_ERR_SHORT &&
            res != HARPOON_LINK_ERR_BAD_MAGIC && res != HARPOON_LINK_ERR_VERSION &&
            res != HARPOON_LINK_ERR_LENGTH) {
            uint32_t stored = (uint32_t)buf[len - 4u] | ((uint32_t)buf[len - 3u] << 8) |
                              ((uint32_t)buf[len - 2u] << 16) | ((uint32_t)buf[len - 1u] << 24);
            int crc_ok = reference_crc(buf, len - 4u) == stored;
            ORACLE(crc_ok == (res != HARPOON_LINK_ERR_BAD_CRC), "CRC verdict disagrees");
        }
        if (res == HARPOON_LINK_OK) {
            uint8_t again[HARPOON_LINK_MAX_FRAME];
            size_t n = 0;
            decoded++;
            ORACLE(harpoon_link_encode(&out, again, sizeof again, &n) == HARPOON_LINK_OK,
                   "decoded frame does not encode");
            if (!(out.type == HARPOON_LINK_STATUS && (buf[22] != 0u || buf[23] != 0u))) {
                ORACLE(n == len && memcmp(again, buf, len) == 0, "decode/encode round trip");
            }
        }
        /* Filter against the reference rule. */
        {
            harpoon_link_counts before = filter.counts;
            harpoon_link_verdict want;
            harpoon_link_result e;
            if (res == HARPOON_LINK_ERR_BAD_CRC) {
                want = HARPOON_LINK_REJECTED_BAD_CRC;
            } else if (res != HARPOON_LINK_OK) {
                want = HARPOON_LINK_REJECTED_MALFORMED;
            } else if (!ref_has_last) {
                want = HARPOON_LINK_ACCEPTED;
            } else {
                int64_t d = (int64_t)out.seq - (int64_t)ref_last;
                if (d > 2147483647) {
                    d -= 4294967296;
                } else if (d < -2147483648LL) {
                    d += 4294967296;
                }
                /* ahead as i32: 0 duplicate, < 0 older (-2^31 included), > 0 newer */
                want = d == 0 ? HARPOON_LINK_REJECTED_DUPLICATE
                              : ((d < 0 || d == 2147483648LL) ? HARPOON_LINK_REJECTED_OUT_OF_ORDER
                                                              : HARPOON_LINK_ACCEPTED);
            }
            v = harpoon_link_filter_accept(&filter, buf, len, NULL, &e);
            ORACLE(v == want && e == res, "filter verdict %d, reference %d", (int)v, (int)want);
            if (v == HARPOON_LINK_ACCEPTED) {
                ref_has_last = 1;
                ref_last = out.seq;
                accepted++;
            }
            ORACLE(filter.counts.received == before.received + 1u, "received count");
            ORACLE(filter.counts.received == filter.counts.accepted + filter.counts.bad_crc +
                                                 filter.counts.malformed + filter.counts.duplicate +
                                                 filter.counts.out_of_order,
                   "counts add up");
        }
        /* The robot; valid host frames are sent with increasing sequence numbers now and then
         * so it also changes state. */
        now += below(8u) == 0u ? below(80000u) : below(3000u);
        if (valid && below(2u) && src.type != HARPOON_LINK_STATUS) {
            static uint32_t robot_seq;
            size_t n = 0;
            src.seq = ++robot_seq;
            if (harpoon_link_encode(&src, tmp, sizeof tmp, &n) == HARPOON_LINK_OK) {
                (void)harpoon_link_receive(&link, tmp, n, now);
            }
        } else {
            (void)harpoon_link_receive(&link, buf, len, now);
        }
        harpoon_link_poll(&link, now);
        ORACLE(harpoon_link_get_state(&link) <= HARPOON_LINK_STOPPED, "state out of range");
        (void)harpoon_link_next_deadline_us(&link);
        free(buf);
    }
    ORACLE(r.motor_nonzero_not_flying == 0u, "motor commanded while not flying");
    printf("fuzz: %lu inputs (%lu random, %lu mutated, %lu valid) in %.2f s CPU; %lu decoded, "
           "%lu accepted by the filter; robot sent %lu status frames, state %u; %lu failures\n",
           i, kinds[0], kinds[1], kinds[2], (double)(clock() - start) / CLOCKS_PER_SEC, decoded,
           accepted, r.sends, (unsigned)harpoon_link_get_state(&link), failures);
    return failures == 0u ? 0 : 1;
}
