/*
 * harpoon_link: the robot's side of the Harpoon robot link. See harpoon_link.h and
 * hil/PROTOCOL.md section 1. Portable C99: no heap, only memcpy/memset from libc, every read
 * bounds-checked before it happens, bytes assembled with unsigned shifts (no struct punning, no
 * unaligned access, no signed overflow). Assumes IEEE 754 binary32 `float` (checked below).
 */
#include "harpoon_link.h"

#include <string.h>

/* A compile error ("negative array size") if float is not 32 bits. */
typedef char harpoon_link_float_is_32_bits[(sizeof(float) == 4u) ? 1 : -1];

/* Payload sizes by type. */
#define COMMAND_PAYLOAD 12u
#define STOP_PAYLOAD 1u

/* ---- little-endian helpers ------------------------------------------------------------ */

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)((uint16_t)p[0] | (uint16_t)((uint16_t)p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint64_t get_u64(const uint8_t *p)
{
    return (uint64_t)get_u32(p) | ((uint64_t)get_u32(p + 4) << 32);
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xffu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xffu);
    p[1] = (uint8_t)((v >> 8) & 0xffu);
    p[2] = (uint8_t)((v >> 16) & 0xffu);
    p[3] = (uint8_t)(v >> 24);
}

static void put_u64(uint8_t *p, uint64_t v)
{
    put_u32(p, (uint32_t)(v & 0xffffffffu));
    put_u32(p + 4, (uint32_t)(v >> 32));
}

static uint32_t float_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static float bits_float(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* Finite: the exponent field is not all ones (IEEE 754 binary32), tested on the bits. */
static bool bits_finite(uint32_t u)
{
    return (u & 0x7f800000u) != 0x7f800000u;
}

/* ---- CRC-32 ----------------------------------------------------------------------------- */

/* Reflected polynomial 0xEDB88320, four bits at a time (64 bytes of table). */
static const uint32_t crc_nibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
};

uint32_t harpoon_link_crc32(const uint8_t *bytes, size_t len)
{
    uint32_t crc = 0xffffffffu;
    size_t i;
    if (bytes == NULL) {
        return 0u;
    }
    for (i = 0; i < len; i++) {
        crc ^= (uint32_t)bytes[i];
        crc = (crc >> 4) ^ crc_nibble[crc & 0x0fu];
        crc = (crc >> 4) ^ crc_nibble[crc & 0x0fu];
    }
    return crc ^ 0xffffffffu;
}

/* ---- frames ----------------------------------------------------------------------------- */

static const uint8_t magic[4] = {0x48u, 0x52u, 0x50u, 0x4Eu}; /* "HRPN" */

harpoon_link_result harpoon_link_decode(const uint8_t *bytes, size_t len, harpoon_link_frame *out)
{
    size_t declared;
    size_t body;
    const uint8_t *p;
    if (out == NULL) {
        return HARPOON_LINK_ERR_BUFFER;
    }
    memset(out, 0, sizeof *out);
    if (bytes == NULL || len < HARPOON_LINK_HEADER_SIZE + HARPOON_LINK_CRC_SIZE) {
        return HARPOON_LINK_ERR_SHORT;
    }
    if (bytes[0] != magic[0] || bytes[1] != magic[1] || bytes[2] != magic[2] ||
        bytes[3] != magic[3]) {
        return HARPOON_LINK_ERR_BAD_MAGIC;
    }
    if (bytes[4] != HARPOON_LINK_VERSION) {
        return HARPOON_LINK_ERR_VERSION;
    }
    declared = (size_t)get_u16(bytes + 6);
    if (declared != len - (HARPOON_LINK_HEADER_SIZE + HARPOON_LINK_CRC_SIZE)) {
        return HARPOON_LINK_ERR_LENGTH;
    }
    /* From here len == 24 + declared, so every read below is inside the datagram. */
    body = HARPOON_LINK_HEADER_SIZE + declared;
    if (harpoon_link_crc32(bytes, body) != get_u32(bytes + body)) {
        return HARPOON_LINK_ERR_BAD_CRC;
    }
    p = bytes + HARPOON_LINK_HEADER_SIZE;
    switch (bytes[5]) {
    case HARPOON_LINK_COMMAND: {
        uint32_t b[3];
        unsigned i;
        if (declared != COMMAND_PAYLOAD) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        for (i = 0; i < 3u; i++) {
            b[i] = get_u32(p + 4u * i);
            if (!bits_finite(b[i])) {
                return HARPOON_LINK_ERR_BAD_PAYLOAD;
            }
        }
        for (i = 0; i < 3u; i++) {
            out->omega_cmd[i] = bits_float(b[i]);
        }
        break;
    }
    case HARPOON_LINK_ARM:
    case HARPOON_LINK_RELEASE:
    case HARPOON_LINK_FIRE:
    case HARPOON_LINK_HEARTBEAT:
    case HARPOON_LINK_PING:
        if (declared != 0u) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        break;
    case HARPOON_LINK_STOP:
        if (declared != STOP_PAYLOAD || p[0] > HARPOON_LINK_STOP_ABORT) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        out->stop_reason = p[0];
        break;
    case HARPOON_LINK_STATUS:
        if (declared != HARPOON_LINK_STATUS_PAYLOAD || p[0] > HARPOON_LINK_STOPPED) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        out->status.state = p[0];
        out->status.flags = p[1];
        out->status.last_accepted_seq = get_u32(p + 4);
        out->status.theta = bits_float(get_u32(p + 8));
        out->status.theta_dot = bits_float(get_u32(p + 12));
        out->status.tau = bits_float(get_u32(p + 16));
        out->status.rx_accepted = get_u32(p + 20);
        out->status.rx_rejected = get_u32(p + 24);
        break;
    case HARPOON_LINK_PONG:
        if (declared != HARPOON_LINK_PONG_PAYLOAD) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        out->ping_seq = get_u32(p);
        out->ping_timestamp_us = get_u64(p + 4);
        break;
    default:
        return HARPOON_LINK_ERR_UNKNOWN_TYPE;
    }
    out->type = bytes[5];
    out->seq = get_u32(bytes + 8);
    out->timestamp_us = get_u64(bytes + 12);
    return HARPOON_LINK_OK;
}

harpoon_link_result harpoon_link_encode(const harpoon_link_frame *frame, uint8_t *buf, size_t cap,
                                        size_t *len)
{
    uint8_t payload[HARPOON_LINK_MAX_PAYLOAD];
    size_t n;
    size_t total;
    if (frame == NULL || buf == NULL || len == NULL) {
        return HARPOON_LINK_ERR_BUFFER;
    }
    memset(payload, 0, sizeof payload);
    switch (frame->type) {
    case HARPOON_LINK_COMMAND: {
        unsigned i;
        for (i = 0; i < 3u; i++) {
            uint32_t b = float_bits(frame->omega_cmd[i]);
            if (!bits_finite(b)) {
                return HARPOON_LINK_ERR_BAD_PAYLOAD;
            }
            put_u32(payload + 4u * i, b);
        }
        n = COMMAND_PAYLOAD;
        break;
    }
    case HARPOON_LINK_ARM:
    case HARPOON_LINK_RELEASE:
    case HARPOON_LINK_FIRE:
    case HARPOON_LINK_HEARTBEAT:
    case HARPOON_LINK_PING:
        n = 0u;
        break;
    case HARPOON_LINK_STOP:
        if (frame->stop_reason > HARPOON_LINK_STOP_ABORT) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        payload[0] = frame->stop_reason;
        n = STOP_PAYLOAD;
        break;
    case HARPOON_LINK_STATUS: {
        const harpoon_link_status *s = &frame->status;
        if (s->state > HARPOON_LINK_STOPPED) {
            return HARPOON_LINK_ERR_BAD_PAYLOAD;
        }
        payload[0] = s->state;
        payload[1] = s->flags;
        put_u32(payload + 4, s->last_accepted_seq);
        put_u32(payload + 8, float_bits(s->theta));
        put_u32(payload + 12, float_bits(s->theta_dot));
        put_u32(payload + 16, float_bits(s->tau));
        put_u32(payload + 20, s->rx_accepted);
        put_u32(payload + 24, s->rx_rejected);
        n = HARPOON_LINK_STATUS_PAYLOAD;
        break;
    }
    case HARPOON_LINK_PONG:
        put_u32(payload, frame->ping_seq);
        put_u64(payload + 4, frame->ping_timestamp_us);
        n = HARPOON_LINK_PONG_PAYLOAD;
        break;
    default:
        return HARPOON_LINK_ERR_UNKNOWN_TYPE;
    }
    total = HARPOON_LINK_HEADER_SIZE + n + HARPOON_LINK_CRC_SIZE;
    if (cap < total) {
        return HARPOON_LINK_ERR_BUFFER;
    }
    memcpy(buf, magic, sizeof magic);
    buf[4] = (uint8_t)HARPOON_LINK_VERSION;
    buf[5] = frame->type;
    put_u16(buf + 6, (uint16_t)n);
    put_u32(buf + 8, frame->seq);
    put_u64(buf + 12, frame->timestamp_us);
    if (n > 0u) {
        memcpy(buf + HARPOON_LINK_HEADER_SIZE, payload, n);
    }
    put_u32(buf + HARPOON_LINK_HEADER_SIZE + n, harpoon_link_crc32(buf, HARPOON_LINK_HEADER_SIZE + n));
    *len = total;
    return HARPOON_LINK_OK;
}

/* ---- receive filter --------------------------------------------------------------------- */

void harpoon_link_filter_init(harpoon_link_filter *filter)
{
    if (filter != NULL) {
        memset(filter, 0, sizeof *filter);
        filter->has_last = false;
    }
}

harpoon_link_verdict harpoon_link_filter_accept(harpoon_link_filter *filter, const uint8_t *bytes,
                                                size_t len, harpoon_link_frame *out,
                                                harpoon_link_result *error)
{
    harpoon_link_frame local;
    harpoon_link_frame *f = (out != NULL) ? out : &local;
    harpoon_link_result r = harpoon_link_decode(bytes, len, f);
    if (error != NULL) {
        *error = r;
    }
    if (filter == NULL) {
        return HARPOON_LINK_REJECTED_MALFORMED;
    }
    filter->counts.received++;
    if (r != HARPOON_LINK_OK) {
        if (r == HARPOON_LINK_ERR_BAD_CRC) {
            filter->counts.bad_crc++;
            return HARPOON_LINK_REJECTED_BAD_CRC;
        }
        filter->counts.malformed++;
        return HARPOON_LINK_REJECTED_MALFORMED;
    }
    if (filter->has_last) {
        /* Serial-number arithmetic as the host's `(seq - last) as i32 > 0`, in unsigned
         * arithmetic (no implementation-defined conversion): ahead in [1, 2^31 - 1] is newer,
         * 0 is a duplicate, [2^31, 2^32 - 1] (negative as i32) is older. */
        uint32_t ahead = f->seq - filter->last;
        if (ahead == 0u) {
            filter->counts.duplicate++;
            return HARPOON_LINK_REJECTED_DUPLICATE;
        }
        if (ahead >= 0x80000000u) {
            filter->counts.out_of_order++;
            return HARPOON_LINK_REJECTED_OUT_OF_ORDER;
        }
    }
    filter->has_last = true;
    filter->last = f->seq;
    filter->counts.accepted++;
    return HARPOON_LINK_ACCEPTED;
}

/* ---- the robot -------------------------------------------------------------------------- */

void harpoon_link_init(harpoon_link *link, const harpoon_link_config *config,
                       const harpoon_link_callbacks *callbacks, void *user, uint64_t now_us)
{
    if (link == NULL) {
        return;
    }
    memset(link, 0, sizeof *link);
    if (callbacks != NULL) {
        link->cb = *callbacks;
    }
    link->user = user;
    link->watchdog_us = HARPOON_LINK_WATCHDOG_US;
    link->status_period_us = HARPOON_LINK_STATUS_PERIOD_US;
    if (config != NULL && config->watchdog_us != 0u) {
        link->watchdog_us = config->watchdog_us;
    }
    if (config != NULL && config->status_period_us != 0u) {
        link->status_period_us = config->status_period_us;
    }
    harpoon_link_filter_init(&link->filter);
    link->state = (uint8_t)HARPOON_LINK_IDLE;
    link->flags = 0u;
    link->status_due = false;
    link->last_feed_us = now_us;
    link->next_status_us = now_us + link->status_period_us;
}

static void motor_stop(harpoon_link *link, uint8_t reason)
{
    static const float zero[3] = {0.0f, 0.0f, 0.0f};
    if (link->cb.motor != NULL) {
        link->cb.motor(link->user, zero);
    }
    link->state = (uint8_t)HARPOON_LINK_STOPPED;
    link->flags = (uint8_t)(link->flags | HARPOON_LINK_FLAG_MOTOR_STOPPED);
    if (link->cb.stopped != NULL) {
        link->cb.stopped(link->user, reason);
    }
}

harpoon_link_verdict harpoon_link_receive(harpoon_link *link, const uint8_t *bytes, size_t len,
                                          uint64_t now_us)
{
    harpoon_link_frame f;
    harpoon_link_verdict v;
    uint8_t state_before;
    uint8_t flags_before;
    if (link == NULL) {
        return HARPOON_LINK_REJECTED_MALFORMED;
    }
    v = harpoon_link_filter_accept(&link->filter, bytes, len, &f, NULL);
    if (v != HARPOON_LINK_ACCEPTED) {
        return v;
    }
    state_before = link->state;
    flags_before = link->flags;
    switch (f.type) {
    case HARPOON_LINK_ARM:
        if (link->state == HARPOON_LINK_IDLE) {
            link->state = (uint8_t)HARPOON_LINK_ARMED;
            if (link->cb.arm != NULL) {
                link->cb.arm(link->user);
            }
        } else if (link->state == HARPOON_LINK_STOPPED) {
            /* Re-armed after a stop: back to flying if already released. */
            link->state = (uint8_t)(((link->flags & HARPOON_LINK_FLAG_RELEASED) != 0u)
                                        ? HARPOON_LINK_FLYING
                                        : HARPOON_LINK_ARMED);
            link->flags = (uint8_t)(link->flags & ~(HARPOON_LINK_FLAG_MOTOR_STOPPED |
                                                    HARPOON_LINK_FLAG_WATCHDOG_TRIPPED));
            if (link->cb.arm != NULL) {
                link->cb.arm(link->user);
            }
        }
        break;
    case HARPOON_LINK_RELEASE:
        if (link->state == HARPOON_LINK_ARMED) {
            link->state = (uint8_t)HARPOON_LINK_FLYING;
            link->flags = (uint8_t)(link->flags | HARPOON_LINK_FLAG_RELEASED);
            if (link->cb.release != NULL) {
                link->cb.release(link->user);
            }
        } else {
            link->ignored++;
        }
        break;
    case HARPOON_LINK_COMMAND:
        if (link->state == HARPOON_LINK_FLYING) {
            link->commands++;
            if (link->cb.motor != NULL) {
                link->cb.motor(link->user, f.omega_cmd);
            }
        } else if (link->state != HARPOON_LINK_ARMED) {
            link->ignored++;
        }
        break;
    case HARPOON_LINK_FIRE:
        if (link->state == HARPOON_LINK_FLYING && (link->flags & HARPOON_LINK_FLAG_GEAR_FIRED) == 0u) {
            link->flags = (uint8_t)(link->flags | HARPOON_LINK_FLAG_GEAR_FIRED);
            if (link->cb.fire != NULL) {
                link->cb.fire(link->user);
            }
        } else {
            link->ignored++;
        }
        break;
    case HARPOON_LINK_STOP:
        motor_stop(link, f.stop_reason);
        break;
    case HARPOON_LINK_HEARTBEAT:
        break;
    case HARPOON_LINK_PING:
        /* Answered from harpoon_link_poll, after the port took the ping's source as the host
         * address; a later ping before that poll replaces this one. */
        link->pong_due = true;
        link->ping_seq = f.seq;
        link->ping_timestamp_us = f.timestamp_us;
        break;
    default: /* a status or pong frame from the host */
        link->ignored++;
        break;
    }
    link->last_feed_us = now_us;
    if (link->state != state_before || link->flags != flags_before) {
        link->status_due = true;
    }
    return v;
}

bool harpoon_link_send_status(harpoon_link *link, uint64_t now_us)
{
    harpoon_link_frame f;
    harpoon_link_joint joint;
    uint8_t buf[HARPOON_LINK_MAX_FRAME];
    size_t n = 0u;
    const harpoon_link_counts *c;
    if (link == NULL || !link->filter.has_last) {
        return false;
    }
    memset(&joint, 0, sizeof joint);
    if (link->cb.measure != NULL) {
        link->cb.measure(link->user, &joint);
    }
    c = &link->filter.counts;
    memset(&f, 0, sizeof f);
    link->tx_seq++;
    f.seq = link->tx_seq;
    f.timestamp_us = now_us;
    f.type = (uint8_t)HARPOON_LINK_STATUS;
    f.status.state = link->state;
    f.status.flags = link->flags;
    f.status.last_accepted_seq = link->filter.last;
    f.status.theta = joint.theta;
    f.status.theta_dot = joint.theta_dot;
    f.status.tau = joint.tau;
    f.status.rx_accepted = c->accepted;
    f.status.rx_rejected = c->bad_crc + c->malformed + c->duplicate + c->out_of_order;
    if (harpoon_link_encode(&f, buf, sizeof buf, &n) != HARPOON_LINK_OK) {
        return false;
    }
    if (link->cb.send != NULL) {
        link->cb.send(link->user, buf, n);
    }
    return true;
}

/* Sends the pong of the last accepted ping, stamped `now_us`. */
static void send_pong(harpoon_link *link, uint64_t now_us)
{
    harpoon_link_frame f;
    uint8_t buf[HARPOON_LINK_MAX_FRAME];
    size_t n = 0u;
    memset(&f, 0, sizeof f);
    link->tx_seq++;
    f.seq = link->tx_seq;
    f.timestamp_us = now_us;
    f.type = (uint8_t)HARPOON_LINK_PONG;
    f.ping_seq = link->ping_seq;
    f.ping_timestamp_us = link->ping_timestamp_us;
    if (harpoon_link_encode(&f, buf, sizeof buf, &n) != HARPOON_LINK_OK) {
        return;
    }
    link->pongs++;
    if (link->cb.send != NULL) {
        link->cb.send(link->user, buf, n);
    }
}

void harpoon_link_poll(harpoon_link *link, uint64_t now_us)
{
    if (link == NULL) {
        return;
    }
    if (link->pong_due) {
        link->pong_due = false;
        send_pong(link, now_us);
    }
    if ((link->state == HARPOON_LINK_ARMED || link->state == HARPOON_LINK_FLYING) &&
        now_us >= link->last_feed_us && now_us - link->last_feed_us > link->watchdog_us) {
        motor_stop(link, (uint8_t)HARPOON_LINK_STOP_WATCHDOG);
        link->flags = (uint8_t)(link->flags | HARPOON_LINK_FLAG_WATCHDOG_TRIPPED);
        link->watchdog_trips++;
        link->status_due = true;
    }
    if (link->status_due) {
        link->status_due = false;
        (void)harpoon_link_send_status(link, now_us);
    }
    if (now_us >= link->next_status_us) {
        (void)harpoon_link_send_status(link, now_us);
        link->next_status_us += link->status_period_us;
        if (now_us >= link->next_status_us) {
            /* Fell behind by a whole period: skip ahead rather than bursting. */
            link->next_status_us = now_us + link->status_period_us;
        }
    }
}

uint64_t harpoon_link_next_deadline_us(const harpoon_link *link)
{
    uint64_t t;
    if (link == NULL || link->status_due || link->pong_due) {
        return 0u;
    }
    t = link->next_status_us;
    if (link->state == HARPOON_LINK_ARMED || link->state == HARPOON_LINK_FLYING) {
        /* The watchdog trips strictly after its time. */
        uint64_t w = link->last_feed_us + link->watchdog_us + 1u;
        if (w < t) {
            t = w;
        }
    }
    return t;
}

uint8_t harpoon_link_get_state(const harpoon_link *link)
{
    return (link != NULL) ? link->state : (uint8_t)HARPOON_LINK_IDLE;
}

uint8_t harpoon_link_get_flags(const harpoon_link *link)
{
    return (link != NULL) ? link->flags : 0u;
}

harpoon_link_counts harpoon_link_get_counts(const harpoon_link *link)
{
    harpoon_link_counts c;
    memset(&c, 0, sizeof c);
    if (link != NULL) {
        c = link->filter.counts;
    }
    return c;
}

uint32_t harpoon_link_get_ignored(const harpoon_link *link)
{
    return (link != NULL) ? link->ignored : 0u;
}

uint32_t harpoon_link_get_watchdog_trips(const harpoon_link *link)
{
    return (link != NULL) ? link->watchdog_trips : 0u;
}

uint32_t harpoon_link_get_commands(const harpoon_link *link)
{
    return (link != NULL) ? link->commands : 0u;
}

uint32_t harpoon_link_get_pongs(const harpoon_link *link)
{
    return (link != NULL) ? link->pongs : 0u;
}

size_t harpoon_link_sizeof(void)
{
    return sizeof(harpoon_link);
}
