/*
 * harpoon_link: the robot's side of the Harpoon robot link (hil/PROTOCOL.md section 1,
 * version 1) in portable C99.
 *
 * - Frames: build and parse every frame type (host to robot: command, arm, release, fire,
 *   stop, heartbeat, ping; robot to host: status, pong), CRC-32 (IEEE 802.3, as zlib and
 *   crc32fast).
 * - The receive filter: checks size, magic, version, length, CRC, type and payload in that
 *   order, then accepts only sequence numbers strictly newer than the last accepted one
 *   (serial-number arithmetic), counting every drop by kind.
 * - The robot: idle -> arm -> armed -> release -> flying; commands act only when flying; a stop
 *   frame, or no accepted host frame for the watchdog time (50 ms) while armed or flying, stops
 *   the motor; status frames every 10 ms and at once on any state or flag change; a pong at
 *   once for every ping, in any state.
 *
 * No heap, no libc beyond memcpy/memset, fixed-size buffers, explicit little-endian encoding,
 * and no undefined behaviour for any input bytes. Not thread safe: call every function of one
 * `harpoon_link` from one context (or under one lock). The port provides the callbacks
 * (`harpoon_link_callbacks`) and passes the time (microseconds of a monotonic clock) to every
 * call. See README.md beside this file.
 */
#ifndef HARPOON_LINK_H
#define HARPOON_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Link protocol version spoken. */
#define HARPOON_LINK_VERSION 1u
/** Header bytes (magic .. timestamp). */
#define HARPOON_LINK_HEADER_SIZE 20u
/** CRC bytes at the end of every frame. */
#define HARPOON_LINK_CRC_SIZE 4u
/** Largest payload of any frame type (status: 28; room for growth as on the host side). */
#define HARPOON_LINK_MAX_PAYLOAD 40u
/** Largest frame: a receive buffer of this size holds any valid frame. */
#define HARPOON_LINK_MAX_FRAME (HARPOON_LINK_HEADER_SIZE + HARPOON_LINK_MAX_PAYLOAD + HARPOON_LINK_CRC_SIZE)
/** Status payload bytes. */
#define HARPOON_LINK_STATUS_PAYLOAD 28u
/** Status frame bytes (what `send` is given for a status). */
#define HARPOON_LINK_STATUS_FRAME (HARPOON_LINK_HEADER_SIZE + HARPOON_LINK_STATUS_PAYLOAD + HARPOON_LINK_CRC_SIZE)
/** Pong payload bytes: u32 ping sequence number, u64 ping timestamp. */
#define HARPOON_LINK_PONG_PAYLOAD 12u
/** Pong frame bytes (what `send` is given for a pong). */
#define HARPOON_LINK_PONG_FRAME (HARPOON_LINK_HEADER_SIZE + HARPOON_LINK_PONG_PAYLOAD + HARPOON_LINK_CRC_SIZE)
/** Default watchdog (PROTOCOL.md): motor stop after 50 ms without an accepted host frame. */
#define HARPOON_LINK_WATCHDOG_US 50000u
/** Default period of unsolicited status frames (PROTOCOL.md): 10 ms. */
#define HARPOON_LINK_STATUS_PERIOD_US 10000u

/** Frame type bytes. */
typedef enum {
    HARPOON_LINK_COMMAND = 0x01,   /**< f32 omega_cmd[3], rad/s (host to robot) */
    HARPOON_LINK_ARM = 0x02,       /**< enable the motor, still held */
    HARPOON_LINK_RELEASE = 0x03,   /**< open the releaser (only when armed) */
    HARPOON_LINK_FIRE = 0x04,      /**< fire the landing gear (only when flying) */
    HARPOON_LINK_STOP = 0x05,      /**< u8 reason; motor stop until a new arm */
    HARPOON_LINK_HEARTBEAT = 0x06, /**< feeds the watchdog */
    HARPOON_LINK_PING = 0x07,      /**< asks for a pong at once (round trip, clock offset) */
    HARPOON_LINK_STATUS = 0x81,    /**< robot to host, 28-byte payload */
    HARPOON_LINK_PONG = 0x82       /**< robot to host: u32 ping seq, u64 ping timestamp */
} harpoon_link_type;

/** Robot states (status byte 0). */
typedef enum {
    HARPOON_LINK_IDLE = 0,
    HARPOON_LINK_ARMED = 1,
    HARPOON_LINK_FLYING = 2,
    HARPOON_LINK_STOPPED = 3
} harpoon_link_state;

/** Status flag bits (status byte 1). */
#define HARPOON_LINK_FLAG_RELEASED 0x01u
#define HARPOON_LINK_FLAG_GEAR_FIRED 0x02u
#define HARPOON_LINK_FLAG_WATCHDOG_TRIPPED 0x04u
#define HARPOON_LINK_FLAG_MOTOR_STOPPED 0x08u

/** Stop reasons of a stop frame (0..4), and the watchdog's own (not on the wire). */
#define HARPOON_LINK_STOP_DONE 0u
#define HARPOON_LINK_STOP_OPERATOR 1u
#define HARPOON_LINK_STOP_MOCAP_STALE 2u
#define HARPOON_LINK_STOP_LINK_LOST 3u
#define HARPOON_LINK_STOP_ABORT 4u
#define HARPOON_LINK_STOP_WATCHDOG 255u

/** Result of decoding or encoding one frame; the checks run in this order. */
typedef enum {
    HARPOON_LINK_OK = 0,
    HARPOON_LINK_ERR_SHORT = 1,        /**< fewer than 24 bytes */
    HARPOON_LINK_ERR_BAD_MAGIC = 2,    /**< not "HRPN" */
    HARPOON_LINK_ERR_VERSION = 3,      /**< another protocol version */
    HARPOON_LINK_ERR_LENGTH = 4,       /**< payload length != datagram length - 24 */
    HARPOON_LINK_ERR_BAD_CRC = 5,      /**< CRC mismatch */
    HARPOON_LINK_ERR_UNKNOWN_TYPE = 6, /**< unknown type byte */
    HARPOON_LINK_ERR_BAD_PAYLOAD = 7,  /**< size or value wrong for the type */
    HARPOON_LINK_ERR_BUFFER = 8        /**< encoder: output buffer too small; or a bad argument */
} harpoon_link_result;

/** Verdict of the receive filter on one datagram. */
typedef enum {
    HARPOON_LINK_ACCEPTED = 0,
    HARPOON_LINK_REJECTED_BAD_CRC = 1,
    HARPOON_LINK_REJECTED_MALFORMED = 2, /**< any other decode error */
    HARPOON_LINK_REJECTED_DUPLICATE = 3,
    HARPOON_LINK_REJECTED_OUT_OF_ORDER = 4
} harpoon_link_verdict;

/** A status payload. */
typedef struct {
    uint8_t state;              /**< harpoon_link_state */
    uint8_t flags;              /**< HARPOON_LINK_FLAG_* */
    uint32_t last_accepted_seq; /**< last accepted host sequence number (0 before any) */
    float theta;                /**< joint angle (rad) */
    float theta_dot;            /**< joint rate (rad/s) */
    float tau;                  /**< motor torque about the joint axis (N m) */
    uint32_t rx_accepted;       /**< host frames accepted */
    uint32_t rx_rejected;       /**< host frames rejected */
} harpoon_link_status;

/** One decoded frame. Only the fields of `type` are meaningful (the others are zero). */
typedef struct {
    uint32_t seq;
    uint64_t timestamp_us;
    uint8_t type;                /**< harpoon_link_type */
    float omega_cmd[3];          /**< COMMAND: finite */
    uint8_t stop_reason;         /**< STOP: 0..4 */
    harpoon_link_status status;  /**< STATUS */
    uint32_t ping_seq;           /**< PONG: the ping's sequence number */
    uint64_t ping_timestamp_us;  /**< PONG: the ping's timestamp (host clock), echoed */
} harpoon_link_frame;

/** Counters of a receive filter (wrap at 2^32). */
typedef struct {
    uint32_t received;
    uint32_t accepted;
    uint32_t bad_crc;
    uint32_t malformed;
    uint32_t duplicate;
    uint32_t out_of_order;
} harpoon_link_counts;

/** The receive filter: the last accepted sequence number and the counters. */
typedef struct {
    bool has_last;
    uint32_t last;
    harpoon_link_counts counts;
} harpoon_link_filter;

/** The joint as the robot measures it, for status frames. */
typedef struct {
    float theta;
    float theta_dot;
    float tau;
} harpoon_link_joint;

/**
 * What the port provides. `user` is passed back unchanged. Every callback is called from
 * inside `harpoon_link_receive` / `harpoon_link_poll` / `harpoon_link_send_status`; a callback
 * must not call back into the same `harpoon_link`. Any callback may be NULL (then nothing is
 * done for it), but a robot needs `send`, `motor` and `fire`.
 */
typedef struct {
    /** Send one frame (a status or a pong, `len` bytes) to the host: the source address of
     *  the last accepted host frame. Called only after a host frame was accepted. */
    void (*send)(void *user, const uint8_t *bytes, size_t len);
    /** Set the joint-rate command (rad/s, body frame; a revolute joint uses [1], the y axis).
     *  Called with the host's command while flying, and with zeros on every motor stop. */
    void (*motor)(void *user, const float omega_cmd[3]);
    /** Arm accepted: enable the motor driver (the robot is still held). */
    void (*arm)(void *user);
    /** Release accepted (armed): open the releaser. */
    void (*release)(void *user);
    /** Fire accepted (flying, gear not yet fired): trigger the landing gear. */
    void (*fire)(void *user);
    /** Motor stopped (after `motor` got zeros): `reason` 0..4 from a stop frame, or
     *  HARPOON_LINK_STOP_WATCHDOG. */
    void (*stopped)(void *user, uint8_t reason);
    /** Fill in the joint measurement for a status frame (NULL: zeros). */
    void (*measure)(void *user, harpoon_link_joint *joint);
} harpoon_link_callbacks;

/** Timing settings; zero fields take the defaults. */
typedef struct {
    uint32_t watchdog_us;      /**< default HARPOON_LINK_WATCHDOG_US */
    uint32_t status_period_us; /**< default HARPOON_LINK_STATUS_PERIOD_US */
} harpoon_link_config;

/** The robot's side of the link. Treat the fields as private; read them through functions. */
typedef struct {
    harpoon_link_callbacks cb;
    void *user;
    uint32_t watchdog_us;
    uint32_t status_period_us;
    harpoon_link_filter filter;
    uint8_t state;
    uint8_t flags;
    bool status_due;        /**< a state or flag change not yet reported */
    bool pong_due;          /**< a ping not yet answered */
    uint32_t ping_seq;      /**< the last accepted ping's sequence number */
    uint64_t ping_timestamp_us; /**< ... and its timestamp (host clock) */
    uint32_t tx_seq;        /**< sequence number of the last frame sent (status or pong) */
    uint32_t pongs;         /**< pongs sent */
    uint64_t last_feed_us;  /**< time of the last accepted host frame */
    uint64_t next_status_us;
    uint32_t ignored;       /**< accepted frames without effect in their state */
    uint32_t commands;      /**< commands passed to `motor` */
    uint32_t watchdog_trips;
} harpoon_link;

/** CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, as zlib) of `len` bytes. */
uint32_t harpoon_link_crc32(const uint8_t *bytes, size_t len);

/** Decodes one datagram into `out` (zeroed first). Any `len` and any bytes are safe. */
harpoon_link_result harpoon_link_decode(const uint8_t *bytes, size_t len, harpoon_link_frame *out);

/** Encodes `frame` (its `type`'s fields) into `buf` of `cap` bytes; `*len` gets the frame
 *  length. Fails (nothing written to `*len`) on an unknown type or a too small buffer. */
harpoon_link_result harpoon_link_encode(const harpoon_link_frame *frame, uint8_t *buf, size_t cap,
                                        size_t *len);

/** A filter that accepts any first frame, counters zero. */
void harpoon_link_filter_init(harpoon_link_filter *filter);

/** Decodes and filters one datagram (PROTOCOL.md receiver rules); `out` gets the frame when
 *  accepted. `error` (may be NULL) gets the decode result. */
harpoon_link_verdict harpoon_link_filter_accept(harpoon_link_filter *filter, const uint8_t *bytes,
                                                size_t len, harpoon_link_frame *out,
                                                harpoon_link_result *error);

/** Starts a robot link at time `now_us`: idle, filter empty, first status after one period.
 *  `config` and `callbacks` are copied (NULL: defaults, no callbacks). */
void harpoon_link_init(harpoon_link *link, const harpoon_link_config *config,
                       const harpoon_link_callbacks *callbacks, void *user, uint64_t now_us);

/** One datagram from the host, received at `now_us`: filtered, then acted on (callbacks).
 *  A state or flag change makes a status frame due: call `harpoon_link_poll` next (after
 *  taking the datagram's source as the host address if it was accepted). */
harpoon_link_verdict harpoon_link_receive(harpoon_link *link, const uint8_t *bytes, size_t len,
                                          uint64_t now_us);

/** Timers at `now_us`: the watchdog (motor stop), a due pong, a due status frame, the
 *  periodic status.
 *  Call it after every receive and at least every millisecond (or at
 *  `harpoon_link_next_deadline_us`). */
void harpoon_link_poll(harpoon_link *link, uint64_t now_us);

/** The earliest time `harpoon_link_poll` has something to do (a pong or status frame, the
 *  watchdog). */
uint64_t harpoon_link_next_deadline_us(const harpoon_link *link);

/** Builds a status frame stamped `now_us` and passes it to `send` (nothing before the first
 *  accepted host frame: there is no host yet). Returns whether it was sent. */
bool harpoon_link_send_status(harpoon_link *link, uint64_t now_us);

/** The robot state (harpoon_link_state). */
uint8_t harpoon_link_get_state(const harpoon_link *link);
/** The status flags (HARPOON_LINK_FLAG_*). */
uint8_t harpoon_link_get_flags(const harpoon_link *link);
/** The receive filter's counters. */
harpoon_link_counts harpoon_link_get_counts(const harpoon_link *link);
/** Accepted frames that had no effect in their state (fire while held, ...). */
uint32_t harpoon_link_get_ignored(const harpoon_link *link);
/** Watchdog trips so far. */
uint32_t harpoon_link_get_watchdog_trips(const harpoon_link *link);
/** Commands passed to the `motor` callback (flying). */
uint32_t harpoon_link_get_commands(const harpoon_link *link);
/** Pongs sent (one per accepted ping). */
uint32_t harpoon_link_get_pongs(const harpoon_link *link);
/** sizeof(harpoon_link), for bindings that keep the struct opaque (the Rust emulator). */
size_t harpoon_link_sizeof(void);

#ifdef __cplusplus
}
#endif

#endif /* HARPOON_LINK_H */
