/*
 * The C side of the shared link vectors (../vectors.txt, format in its header), and the robot
 * behaviour of harpoon_link (state machine, watchdog, status timing) against PROTOCOL.md.
 *
 *   check_vectors VECTORS_FILE
 *
 * Prints one line per failure and a summary; exit status 0 only if everything passed. A test
 * program: it uses stdio and stdlib (the library itself does not). Built and run by
 * hil/tests/firmware.rs with -std=c99 -Wall -Wextra -Werror -pedantic, and again with
 * -fsanitize=address,undefined.
 */
#include "../harpoon_link.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static unsigned failures;
static unsigned checks;

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        checks++;                                                                                  \
        if (!(cond)) {                                                                             \
            failures++;                                                                            \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);                                            \
            printf(__VA_ARGS__);                                                                   \
            printf("\n");                                                                          \
        }                                                                                          \
    } while (0)

/* ---- vectors file ----------------------------------------------------------------------- */

#define MAX_TOKENS 16
#define MAX_LINE 4096

static int unhex(const char *s, uint8_t *out, size_t cap, size_t *len)
{
    size_t n = strlen(s);
    size_t i;
    *len = 0;
    if (strcmp(s, "-") == 0) {
        return 0;
    }
    if (n % 2u != 0u || n / 2u > cap) {
        return -1;
    }
    for (i = 0; i < n / 2u; i++) {
        char pair[3];
        char *end;
        pair[0] = s[2u * i];
        pair[1] = s[2u * i + 1u];
        pair[2] = 0;
        out[i] = (uint8_t)strtoul(pair, &end, 16);
        if (*end != 0) {
            return -1;
        }
    }
    *len = n / 2u;
    return 0;
}

static const char *type_name(uint8_t t)
{
    switch (t) {
    case HARPOON_LINK_COMMAND:
        return "command";
    case HARPOON_LINK_ARM:
        return "arm";
    case HARPOON_LINK_RELEASE:
        return "release";
    case HARPOON_LINK_FIRE:
        return "fire";
    case HARPOON_LINK_STOP:
        return "stop";
    case HARPOON_LINK_HEARTBEAT:
        return "heartbeat";
    case HARPOON_LINK_PING:
        return "ping";
    case HARPOON_LINK_STATUS:
        return "status";
    case HARPOON_LINK_PONG:
        return "pong";
    default:
        return "?";
    }
}

static const char *error_name(harpoon_link_result r)
{
    switch (r) {
    case HARPOON_LINK_OK:
        return "ok";
    case HARPOON_LINK_ERR_SHORT:
        return "short";
    case HARPOON_LINK_ERR_BAD_MAGIC:
        return "bad_magic";
    case HARPOON_LINK_ERR_VERSION:
        return "version";
    case HARPOON_LINK_ERR_LENGTH:
        return "length";
    case HARPOON_LINK_ERR_BAD_CRC:
        return "bad_crc";
    case HARPOON_LINK_ERR_UNKNOWN_TYPE:
        return "unknown_type";
    case HARPOON_LINK_ERR_BAD_PAYLOAD:
        return "bad_payload";
    case HARPOON_LINK_ERR_BUFFER:
        return "buffer";
    }
    return "?";
}

static const char *verdict_name(harpoon_link_verdict v)
{
    switch (v) {
    case HARPOON_LINK_ACCEPTED:
        return "accepted";
    case HARPOON_LINK_REJECTED_BAD_CRC:
        return "bad_crc";
    case HARPOON_LINK_REJECTED_MALFORMED:
        return "malformed";
    case HARPOON_LINK_REJECTED_DUPLICATE:
        return "duplicate";
    case HARPOON_LINK_REJECTED_OUT_OF_ORDER:
        return "out_of_order";
    }
    return "?";
}

static uint32_t bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static float from_bits(const char *hex)
{
    uint32_t u = (uint32_t)strtoul(hex, NULL, 16);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static unsigned long long num(const char *s)
{
    return strtoull(s, NULL, 10);
}

/* Expected fields (tokens after ok/ok_decode_only) against a decoded frame. */
static int fields_match(const char *name, char **t, int nt, const harpoon_link_frame *f)
{
    int ok = 1;
    if (nt < 3 || strcmp(t[0], type_name(f->type)) != 0 || num(t[1]) != f->seq ||
        num(t[2]) != f->timestamp_us) {
        printf("FAIL %s: header/type (%s seq %lu ts %llu)\n", name, type_name(f->type),
               (unsigned long)f->seq, (unsigned long long)f->timestamp_us);
        return 0;
    }
    switch (f->type) {
    case HARPOON_LINK_COMMAND:
        ok = nt == 6 && bits(f->omega_cmd[0]) == bits(from_bits(t[3])) &&
             bits(f->omega_cmd[1]) == bits(from_bits(t[4])) &&
             bits(f->omega_cmd[2]) == bits(from_bits(t[5]));
        break;
    case HARPOON_LINK_STOP:
        ok = nt == 4 && num(t[3]) == f->stop_reason;
        break;
    case HARPOON_LINK_STATUS:
        ok = nt == 11 && num(t[3]) == f->status.state && num(t[4]) == f->status.flags &&
             num(t[5]) == f->status.last_accepted_seq &&
             bits(f->status.theta) == bits(from_bits(t[6])) &&
             bits(f->status.theta_dot) == bits(from_bits(t[7])) &&
             bits(f->status.tau) == bits(from_bits(t[8])) && num(t[9]) == f->status.rx_accepted &&
             num(t[10]) == f->status.rx_rejected;
        break;
    case HARPOON_LINK_PONG:
        ok = nt == 5 && num(t[3]) == f->ping_seq && num(t[4]) == f->ping_timestamp_us;
        break;
    default:
        ok = nt == 3;
        break;
    }
    if (!ok) {
        printf("FAIL %s: payload fields differ\n", name);
    }
    return ok;
}

static int run_vectors(const char *path, unsigned *frames, unsigned *sequences, unsigned *feeds)
{
    static char line[MAX_LINE];
    FILE *fp = fopen(path, "r");
    harpoon_link_filter filter;
    int in_sequence = 0;
    char sequence[128] = "";
    unsigned lineno = 0;
    if (fp == NULL) {
        printf("FAIL cannot open %s\n", path);
        return -1;
    }
    while (fgets(line, sizeof line, fp) != NULL) {
        char *t[MAX_TOKENS];
        int nt = 0;
        char *hash = strchr(line, '#');
        char *tok;
        uint8_t bytes[512];
        size_t len;
        char name[192];
        lineno++;
        if (hash != NULL) {
            *hash = 0;
        }
        for (tok = strtok(line, " \r\n"); tok != NULL && nt < MAX_TOKENS; tok = strtok(NULL, " \r\n")) {
            t[nt++] = tok;
        }
        if (nt == 0) {
            continue;
        }
        if (strcmp(t[0], "frame") == 0 && nt >= 5) {
            harpoon_link_frame f;
            harpoon_link_result r;
            snprintf(name, sizeof name, "line %u %s", lineno, t[1]);
            CHECK(unhex(t[2], bytes, sizeof bytes, &len) == 0, "%s: bad hex", name);
            r = harpoon_link_decode(bytes, len, &f);
            (*frames)++;
            if (strcmp(t[3], "err") == 0) {
                CHECK(strcmp(t[4], error_name(r)) == 0, "%s: expected %s, got %s", name, t[4],
                      error_name(r));
            } else {
                int reencode = strcmp(t[3], "ok") == 0;
                CHECK(r == HARPOON_LINK_OK, "%s: expected a frame, got %s", name, error_name(r));
                if (r == HARPOON_LINK_OK) {
                    checks++;
                    if (!fields_match(name, t + 4, nt - 4, &f)) {
                        failures++;
                    }
                    if (reencode) {
                        uint8_t again[HARPOON_LINK_MAX_FRAME];
                        size_t n = 0;
                        CHECK(harpoon_link_encode(&f, again, sizeof again, &n) == HARPOON_LINK_OK &&
                                  n == len && memcmp(again, bytes, len) == 0,
                              "%s: re-encoded bytes differ", name);
                        /* One byte short of room is refused, and writes no length. */
                        n = 12345;
                        CHECK(harpoon_link_encode(&f, again, len - 1u, &n) == HARPOON_LINK_ERR_BUFFER &&
                                  n == 12345,
                              "%s: short buffer accepted", name);
                    }
                }
            }
        } else if (strcmp(t[0], "filter") == 0 && nt == 2) {
            CHECK(!in_sequence, "line %u: sequence %s not closed", lineno, sequence);
            harpoon_link_filter_init(&filter);
            in_sequence = 1;
            snprintf(sequence, sizeof sequence, "%s", t[1]);
            (*sequences)++;
        } else if (strcmp(t[0], "feed") == 0 && nt == 4) {
            harpoon_link_frame f;
            harpoon_link_verdict v;
            CHECK(in_sequence, "line %u: feed outside a sequence", lineno);
            CHECK(unhex(t[1], bytes, sizeof bytes, &len) == 0, "line %u: bad hex", lineno);
            v = harpoon_link_filter_accept(&filter, bytes, len, &f, NULL);
            CHECK(strcmp(t[2], verdict_name(v)) == 0, "line %u (%s): expected %s, got %s", lineno,
                  sequence, t[2], verdict_name(v));
            if (strcmp(t[3], "-") != 0) {
                harpoon_link_frame g;
                CHECK(harpoon_link_decode(bytes, len, &g) == HARPOON_LINK_OK && g.seq == num(t[3]),
                      "line %u: sequence number", lineno);
            }
            (*feeds)++;
        } else if (strcmp(t[0], "counts") == 0 && nt == 7) {
            harpoon_link_counts c = filter.counts;
            CHECK(in_sequence, "line %u: counts outside a sequence", lineno);
            CHECK(num(t[1]) == c.received && num(t[2]) == c.accepted && num(t[3]) == c.bad_crc &&
                      num(t[4]) == c.malformed && num(t[5]) == c.duplicate &&
                      num(t[6]) == c.out_of_order,
                  "line %u (%s): counts %lu %lu %lu %lu %lu %lu", lineno, sequence,
                  (unsigned long)c.received, (unsigned long)c.accepted, (unsigned long)c.bad_crc,
                  (unsigned long)c.malformed, (unsigned long)c.duplicate,
                  (unsigned long)c.out_of_order);
            in_sequence = 0;
        } else {
            CHECK(0, "line %u: unknown record %s", lineno, t[0]);
        }
    }
    fclose(fp);
    CHECK(!in_sequence, "sequence %s not closed at the end", sequence);
    return 0;
}

/* ---- robot behaviour -------------------------------------------------------------------- */

typedef struct {
    float omega[3];
    unsigned motor_calls;
    unsigned arms;
    unsigned releases;
    unsigned fires;
    unsigned stops;
    uint8_t last_stop_reason;
    unsigned sent;
    harpoon_link_frame last_status;
    unsigned pongs;
    harpoon_link_frame last_pong;
    uint32_t last_tx_seq;
} robot;

/* Statuses count in `sent`, pongs in `pongs`; both share one sequence, +1 per frame. */
static void on_send(void *user, const uint8_t *bytes, size_t len)
{
    robot *r = (robot *)user;
    harpoon_link_frame f;
    CHECK(harpoon_link_decode(bytes, len, &f) == HARPOON_LINK_OK &&
              (f.type == HARPOON_LINK_STATUS || f.type == HARPOON_LINK_PONG),
          "the robot sends valid status and pong frames");
    CHECK(f.seq == r->last_tx_seq + 1u, "robot frames numbered +1 (%lu after %lu)",
          (unsigned long)f.seq, (unsigned long)r->last_tx_seq);
    r->last_tx_seq = f.seq;
    if (f.type == HARPOON_LINK_PONG) {
        CHECK(len == HARPOON_LINK_PONG_FRAME, "pong frame length %lu", (unsigned long)len);
        r->last_pong = f;
        r->pongs++;
        return;
    }
    CHECK(len == HARPOON_LINK_STATUS_FRAME, "status frame length %lu", (unsigned long)len);
    r->last_status = f;
    r->sent++;
}

static void on_motor(void *user, const float omega[3])
{
    robot *r = (robot *)user;
    memcpy(r->omega, omega, sizeof r->omega);
    r->motor_calls++;
}

static void on_arm(void *user) { ((robot *)user)->arms++; }
static void on_release(void *user) { ((robot *)user)->releases++; }
static void on_fire(void *user) { ((robot *)user)->fires++; }

static void on_stopped(void *user, uint8_t reason)
{
    robot *r = (robot *)user;
    r->stops++;
    r->last_stop_reason = reason;
}

static void on_measure(void *user, harpoon_link_joint *j)
{
    (void)user;
    j->theta = 0.5f;
    j->theta_dot = -2.0f;
    j->tau = 0.01f;
}

static uint32_t host_seq;

/* A host frame of `type` (with `value` as omega_cmd[1] or the stop reason). */
static size_t host_frame(uint8_t *buf, uint8_t type, float value, uint64_t t)
{
    harpoon_link_frame f;
    size_t n = 0;
    memset(&f, 0, sizeof f);
    f.type = type;
    f.seq = ++host_seq;
    f.timestamp_us = t;
    f.omega_cmd[1] = value;
    f.stop_reason = (uint8_t)value;
    (void)harpoon_link_encode(&f, buf, HARPOON_LINK_MAX_FRAME, &n);
    return n;
}

static harpoon_link_verdict feed(harpoon_link *l, uint8_t type, float value, uint64_t t)
{
    uint8_t buf[HARPOON_LINK_MAX_FRAME];
    size_t n = host_frame(buf, type, value, t);
    harpoon_link_verdict v = harpoon_link_receive(l, buf, n, t);
    harpoon_link_poll(l, t);
    return v;
}

static void robot_behaviour(void)
{
    harpoon_link l;
    robot r;
    harpoon_link_callbacks cb = {on_send, on_motor, on_arm, on_release, on_fire, on_stopped, on_measure};
    uint8_t buf[HARPOON_LINK_MAX_FRAME];
    size_t n;
    uint64_t t = 1000000u;
    unsigned sent;
    memset(&r, 0, sizeof r);
    harpoon_link_init(&l, NULL, &cb, &r, t);

    /* No host yet: no status even when the period elapses. */
    harpoon_link_poll(&l, t + 20000u);
    CHECK(r.sent == 0u, "status before any host frame");
    t += 20000u;

    /* Ping while idle: a pong at the next poll, echoing the ping's number and timestamp,
     * stamped with the poll's time; no state change, nothing ignored. */
    {
        uint32_t ping_seq;
        n = host_frame(buf, HARPOON_LINK_PING, 0.0f, 777u);
        ping_seq = host_seq;
        CHECK(harpoon_link_receive(&l, buf, n, t) == HARPOON_LINK_ACCEPTED, "ping accepted");
        CHECK(r.pongs == 0u && harpoon_link_next_deadline_us(&l) == 0u,
              "pong due at the next poll");
        harpoon_link_poll(&l, t + 3u);
        CHECK(r.pongs == 1u && r.last_pong.ping_seq == ping_seq &&
                  r.last_pong.ping_timestamp_us == 777u && r.last_pong.timestamp_us == t + 3u,
              "pong echoes the ping, stamped with the robot's clock");
        CHECK(harpoon_link_get_pongs(&l) == 1u && harpoon_link_get_ignored(&l) == 0u &&
                  harpoon_link_get_state(&l) == HARPOON_LINK_IDLE,
              "a ping changes nothing else");
        harpoon_link_poll(&l, t + 4u);
        CHECK(r.pongs == 1u, "one pong per ping");
        /* A duplicate ping is dropped by the filter: no second pong. */
        CHECK(harpoon_link_receive(&l, buf, n, t + 5u) == HARPOON_LINK_REJECTED_DUPLICATE,
              "duplicate ping");
        harpoon_link_poll(&l, t + 5u);
        CHECK(r.pongs == 1u, "no pong for a duplicate");
    }

    /* Command while idle: ignored; arm: armed, a status at once. */
    CHECK(feed(&l, HARPOON_LINK_COMMAND, 5.0f, t) == HARPOON_LINK_ACCEPTED, "command accepted");
    CHECK(r.motor_calls == 0u && harpoon_link_get_ignored(&l) == 1u, "command while idle ignored");
    sent = r.sent;
    CHECK(feed(&l, HARPOON_LINK_FIRE, 0.0f, t) == HARPOON_LINK_ACCEPTED && r.fires == 0u,
          "fire while held does nothing");
    CHECK(feed(&l, HARPOON_LINK_ARM, 0.0f, t) == HARPOON_LINK_ACCEPTED, "arm accepted");
    CHECK(harpoon_link_get_state(&l) == HARPOON_LINK_ARMED && r.arms == 1u, "armed");
    CHECK(r.sent == sent + 1u && r.last_status.status.state == HARPOON_LINK_ARMED,
          "status at once on arming");
    CHECK(r.last_status.status.last_accepted_seq == host_seq &&
              r.last_status.status.rx_accepted == 4u && r.last_status.status.rx_rejected == 1u,
          "status carries the filter's numbers");
    CHECK(bits(r.last_status.status.theta) == bits(0.5f) &&
              bits(r.last_status.status.tau) == bits(0.01f),
          "status carries the measurement");
    /* Command while armed: not applied, not ignored. */
    CHECK(feed(&l, HARPOON_LINK_COMMAND, 5.0f, t) == HARPOON_LINK_ACCEPTED && r.motor_calls == 0u &&
              harpoon_link_get_ignored(&l) == 2u,
          "armed: command held back");
    /* A duplicate is rejected and counted. */
    n = host_frame(buf, HARPOON_LINK_HEARTBEAT, 0.0f, t);
    CHECK(harpoon_link_receive(&l, buf, n, t) == HARPOON_LINK_ACCEPTED, "heartbeat");
    CHECK(harpoon_link_receive(&l, buf, n, t) == HARPOON_LINK_REJECTED_DUPLICATE, "duplicate");
    buf[n - 1u] ^= 1u;
    CHECK(harpoon_link_receive(&l, buf, n, t) == HARPOON_LINK_REJECTED_BAD_CRC, "bad crc");
    /* Release: flying; commands reach the motor; fire once. */
    CHECK(feed(&l, HARPOON_LINK_RELEASE, 0.0f, t) == HARPOON_LINK_ACCEPTED && r.releases == 1u &&
              harpoon_link_get_state(&l) == HARPOON_LINK_FLYING &&
              (harpoon_link_get_flags(&l) & HARPOON_LINK_FLAG_RELEASED) != 0u,
          "released");
    CHECK(r.last_status.status.rx_rejected == 3u, "three rejections reported");
    t += 5000u;
    feed(&l, HARPOON_LINK_COMMAND, 42.5f, t);
    CHECK(r.motor_calls == 1u && bits(r.omega[1]) == bits(42.5f), "command applied");
    feed(&l, HARPOON_LINK_FIRE, 0.0f, t);
    feed(&l, HARPOON_LINK_FIRE, 0.0f, t);
    CHECK(r.fires == 1u && (harpoon_link_get_flags(&l) & HARPOON_LINK_FLAG_GEAR_FIRED) != 0u,
          "the gear fires once");
    /* Periodic status: one per 10 ms, none in between. */
    sent = r.sent;
    harpoon_link_poll(&l, t + 1000u);
    CHECK(r.sent == sent, "no status between periods");
    {
        uint64_t due = l.next_status_us;
        CHECK(harpoon_link_next_deadline_us(&l) == due, "next deadline is the status period");
        feed(&l, HARPOON_LINK_HEARTBEAT, 0.0f, due - 1u);
        CHECK(r.sent == sent, "not yet");
        harpoon_link_poll(&l, due);
        CHECK(r.sent == sent + 1u && l.next_status_us == due + HARPOON_LINK_STATUS_PERIOD_US,
              "status at the period");
        t = due;
    }
    /* Pings feed the watchdog while flying, and are answered in flight. */
    {
        unsigned pongs = r.pongs;
        uint64_t u;
        for (u = t + 40000u; u <= t + 200000u; u += 40000u) {
            feed(&l, HARPOON_LINK_PING, 0.0f, u);
        }
        CHECK(harpoon_link_get_state(&l) == HARPOON_LINK_FLYING && r.pongs == pongs + 5u,
              "pings every 40 ms keep the robot flying, each answered");
        t += 200000u;
    }
    /* Watchdog: 50 ms without a host frame stops the motor; 50 ms exactly does not. */
    {
        uint64_t fed = t;
        feed(&l, HARPOON_LINK_HEARTBEAT, 0.0f, fed);
        harpoon_link_poll(&l, fed + HARPOON_LINK_WATCHDOG_US);
        CHECK(harpoon_link_get_state(&l) == HARPOON_LINK_FLYING, "watchdog at exactly 50 ms");
        CHECK(harpoon_link_next_deadline_us(&l) <= fed + HARPOON_LINK_WATCHDOG_US + 1u,
              "deadline includes the watchdog");
        harpoon_link_poll(&l, fed + HARPOON_LINK_WATCHDOG_US + 1u);
        CHECK(harpoon_link_get_state(&l) == HARPOON_LINK_STOPPED &&
                  (harpoon_link_get_flags(&l) & HARPOON_LINK_FLAG_WATCHDOG_TRIPPED) != 0u &&
                  (harpoon_link_get_flags(&l) & HARPOON_LINK_FLAG_MOTOR_STOPPED) != 0u,
              "watchdog stops the motor");
        CHECK(r.omega[0] == 0.0f && r.omega[1] == 0.0f && r.omega[2] == 0.0f &&
                  r.last_stop_reason == HARPOON_LINK_STOP_WATCHDOG &&
                  harpoon_link_get_watchdog_trips(&l) == 1u,
              "motor commanded to zero by the watchdog");
        CHECK(r.last_status.status.state == HARPOON_LINK_STOPPED, "status at once on the trip");
        t = fed + HARPOON_LINK_WATCHDOG_US + 1u;
    }
    /* Stopped: commands ignored; a new arm resumes flying (released) and clears the flags. */
    {
        unsigned calls = r.motor_calls;
        feed(&l, HARPOON_LINK_COMMAND, 1.0f, t);
        CHECK(r.motor_calls == calls, "stopped: command ignored");
        feed(&l, HARPOON_LINK_ARM, 0.0f, t);
        CHECK(harpoon_link_get_state(&l) == HARPOON_LINK_FLYING &&
                  (harpoon_link_get_flags(&l) &
                   (HARPOON_LINK_FLAG_WATCHDOG_TRIPPED | HARPOON_LINK_FLAG_MOTOR_STOPPED)) == 0u,
              "re-armed after the stop");
        feed(&l, HARPOON_LINK_STOP, (float)HARPOON_LINK_STOP_OPERATOR, t);
        CHECK(harpoon_link_get_state(&l) == HARPOON_LINK_STOPPED &&
                  r.last_stop_reason == HARPOON_LINK_STOP_OPERATOR && r.omega[1] == 0.0f,
              "stop frame stops the motor");
        /* Stopped: no watchdog trip any more. */
        harpoon_link_poll(&l, t + 10u * HARPOON_LINK_WATCHDOG_US);
        CHECK(harpoon_link_get_watchdog_trips(&l) == 1u, "no trip while stopped");
    }
    /* Custom timing. */
    {
        harpoon_link_config cfg = {20000u, 5000u};
        harpoon_link k;
        memset(&r, 0, sizeof r);
        harpoon_link_init(&k, &cfg, &cb, &r, 0u);
        uint64_t u;
        feed(&k, HARPOON_LINK_ARM, 0.0f, 100u);
        for (u = 1000u; u <= 20000u; u += 1000u) {
            harpoon_link_poll(&k, u);
        }
        CHECK(harpoon_link_get_state(&k) == HARPOON_LINK_ARMED, "20 ms watchdog not yet");
        harpoon_link_poll(&k, 100u + 20001u);
        CHECK(harpoon_link_get_state(&k) == HARPOON_LINK_STOPPED, "20 ms watchdog");
        CHECK(r.sent == 6u, "5 ms status period: %u frames", r.sent);
    }
    /* NULL arguments and callbacks are safe. */
    {
        harpoon_link k;
        harpoon_link_frame f;
        size_t m = 0;
        harpoon_link_init(&k, NULL, NULL, NULL, 0u);
        n = host_frame(buf, HARPOON_LINK_ARM, 0.0f, 1u);
        CHECK(harpoon_link_receive(&k, buf, n, 1u) == HARPOON_LINK_ACCEPTED, "no callbacks");
        harpoon_link_poll(&k, 100000u);
        CHECK(harpoon_link_get_state(&k) == HARPOON_LINK_STOPPED, "watchdog without callbacks");
        CHECK(harpoon_link_decode(NULL, 30u, &f) == HARPOON_LINK_ERR_SHORT, "NULL bytes");
        CHECK(harpoon_link_decode(buf, n, NULL) == HARPOON_LINK_ERR_BUFFER, "NULL frame");
        CHECK(harpoon_link_encode(NULL, buf, sizeof buf, &m) == HARPOON_LINK_ERR_BUFFER, "NULL");
        CHECK(harpoon_link_receive(NULL, buf, n, 1u) == HARPOON_LINK_REJECTED_MALFORMED, "NULL");
        harpoon_link_poll(NULL, 0u);
        memset(&f, 0, sizeof f);
        f.type = 0x42;
        CHECK(harpoon_link_encode(&f, buf, sizeof buf, &m) == HARPOON_LINK_ERR_UNKNOWN_TYPE,
              "unknown type refused");
    }
}

int main(int argc, char **argv)
{
    unsigned frames = 0, sequences = 0, feeds = 0;
    static const uint8_t check_string[] = "123456789";
    if (argc != 2) {
        fprintf(stderr, "usage: %s VECTORS_FILE\n", argv[0]);
        return 2;
    }
    /* The CRC-32 check value of the catalogue (IEEE / zlib). */
    CHECK(harpoon_link_crc32(check_string, 9u) == 0xCBF43926u, "CRC-32 check value");
    CHECK(harpoon_link_crc32(check_string, 0u) == 0u, "CRC-32 of nothing");
    run_vectors(argv[1], &frames, &sequences, &feeds);
    CHECK(frames >= 50u && sequences >= 7u, "too few vectors: %u frames, %u sequences", frames,
          sequences);
    robot_behaviour();
    printf("vectors: %u frames, %u filter sequences (%u datagrams); %u checks, %u failures\n",
           frames, sequences, feeds, checks, failures);
    return failures == 0u ? 0 : 1;
}
