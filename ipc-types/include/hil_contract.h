/*
 * The hil message contract, version 5, as C11.
 *
 * Generated from the declarations in ipc-types (`hil contract --c-header`): do not edit.
 * docs/CONTRACT.md explains the fields. Every number is in the host's byte order
 * (little-endian here); every *_ns stamp is CLOCK_MONOTONIC.
 */
#ifndef HIL_CONTRACT_H
#define HIL_CONTRACT_H

#include <assert.h>
#include <stddef.h>
#include <stdint.h>

/* Each struct's size, alignment and field offsets are checked at compile time. */
#ifdef __cplusplus
#define HIL_ALIGNOF alignof
#else
#define HIL_ALIGNOF _Alignof
#endif
#define HIL_CHECK_LAYOUT(T, size, align) \
    static_assert(sizeof(T) == (size) && HIL_ALIGNOF(T) == (align), #T " size or alignment")
#define HIL_CHECK_OFFSET(T, field, offset) \
    static_assert(offsetof(T, field) == (offset), #T "." #field " offset")

#define HIL_CONTRACT_VERSION 5u
#define HIL_MAX_DOF 7
#define HIL_BATCH 32
#define HIL_MAX_RUN_ID_LEN 48

/* The iceoryx2 prefix and service names: printf formats of (run id[, topic]). */
#define HIL_PREFIX_FORMAT "hil_%s_"
#define HIL_SERVICE_NAME_FORMAT "hil/%s/%s"
#define HIL_TOPIC_STATE "state"
#define HIL_TOPIC_TORQUE "torque"
#define HIL_TOPIC_TRUTH "truth"
#define HIL_TOPIC_TELEMETRY "telemetry"
#define HIL_TOPIC_TRUTH_BATCH "truth.batch"
#define HIL_TOPIC_TELEMETRY_BATCH "telemetry.batch"
#define HIL_TOPIC_EVENTS "events"
#define HIL_TOPIC_CONTROL "control"
#define HIL_WAKE_STATE "state.wake"
#define HIL_WAKE_TORQUE "torque.wake"

/* Limits every process opens every service with. */
#define HIL_MAX_PUBLISHERS 4
#define HIL_MAX_SUBSCRIBERS 4
#define HIL_MAX_NODES 8
#define HIL_SUBSCRIBER_MAX_BORROWED_SAMPLES 2
#define HIL_PUBLISHER_MAX_LOANED_SAMPLES 2
#define HIL_MAX_NOTIFIERS 4
#define HIL_MAX_LISTENERS 4

/* The iceoryx2 type name each payload's ports declare. */
#define HIL_TYPE_NAME_STATE "hil::State"
#define HIL_TYPE_NAME_TORQUE "hil::Torque"
#define HIL_TYPE_NAME_TRUTH "hil::Truth"
#define HIL_TYPE_NAME_TELEMETRY "hil::Telemetry"
#define HIL_TYPE_NAME_TRUTH_BATCH "hil::TruthBatch"
#define HIL_TYPE_NAME_TELEMETRY_BATCH "hil::TelemetryBatch"
#define HIL_TYPE_NAME_EVENT "hil::Event"
#define HIL_TYPE_NAME_ANNOUNCE "hil::Announce"

/* Process (carried as uint32_t). */
#define HIL_PROCESS_PLANT 1u
#define HIL_PROCESS_CONTROLLER 2u
#define HIL_PROCESS_MONITOR 3u
#define HIL_PROCESS_SUPERVISOR 4u
#define HIL_PROCESS_VIEWER 5u
#define HIL_PROCESS_BRIDGE 6u

/* AnnounceKind (carried as uint32_t). */
#define HIL_ANNOUNCE_KIND_HELLO 1u
#define HIL_ANNOUNCE_KIND_GOODBYE 2u
#define HIL_ANNOUNCE_KIND_RUN_END 3u
#define HIL_ANNOUNCE_KIND_STARTED 4u

/* EventKind (carried as uint32_t). */
#define HIL_EVENT_KIND_BRAKE_ENGAGED 1u
#define HIL_EVENT_KIND_REARMED 2u
#define HIL_EVENT_KIND_DEADLINE_MISSED 3u
#define HIL_EVENT_KIND_DEADLINE_RECOVERED 4u
#define HIL_EVENT_KIND_CONTROLLER_CHANGED 5u
#define HIL_EVENT_KIND_CONTROLLER_LOST 6u
#define HIL_EVENT_KIND_PLANT_LOST 7u
#define HIL_EVENT_KIND_FAULT_INJECTED 8u
#define HIL_EVENT_KIND_NONFINITE_TORQUE 9u
#define HIL_EVENT_KIND_STALE_TORQUE 10u
#define HIL_EVENT_KIND_MALFORMED_TORQUE 11u
#define HIL_EVENT_KIND_STATE_DIVERGED 12u
#define HIL_EVENT_KIND_CONTRACT_REFUSED 13u
#define HIL_EVENT_KIND_PEER_BRIDGE_LOST 14u
#define HIL_EVENT_KIND_PEER_BRIDGE_RESTORED 15u
#define HIL_EVENT_KIND_FUTURE_TORQUE 16u
#define HIL_EVENT_KIND_IMPOSSIBLE_STAMPS 17u

/* StampFault (carried as uint32_t). */
#define HIL_STAMP_FAULT_ZERO 1u
#define HIL_STAMP_FAULT_SENT_BEFORE_STATE_SENT 2u
#define HIL_STAMP_FAULT_RECEIVED_BEFORE_STATE_SENT 3u
#define HIL_STAMP_FAULT_RECEIVED_AFTER_SENT 4u
#define HIL_STAMP_FAULT_SENT_AFTER_SEEN 5u

/* Bits of State.flags. */
#define HIL_PLANT_FLAGS_BRAKED 0x1u

/* Bits of Truth.flags. */
#define HIL_CYCLE_FLAGS_MISSED 0x1u
#define HIL_CYCLE_FLAGS_STALE_REJECTED 0x2u
#define HIL_CYCLE_FLAGS_NONFINITE_REJECTED 0x4u
#define HIL_CYCLE_FLAGS_SATURATED 0x8u
#define HIL_CYCLE_FLAGS_BRAKED 0x10u
#define HIL_CYCLE_FLAGS_MALFORMED_REJECTED 0x20u
#define HIL_CYCLE_FLAGS_LATE_REJECTED 0x40u
#define HIL_CYCLE_FLAGS_HOST_STALL 0x80u
#define HIL_CYCLE_FLAGS_FUTURE_REJECTED 0x100u
#define HIL_CYCLE_FLAGS_STAMPS_REJECTED 0x200u

/* Bits of Torque.flags. */
#define HIL_TORQUE_FLAGS_HOST_STALL 0x1u

/*
 * When each step of a cycle happened (`CLOCK_MONOTONIC` ns; 0 for a step that did not
 * happen): the hops of its latency, and what a miss is explained by.
 */
typedef struct hil_cycle_stamps {
    /* When the cycle was due (in lockstep: when it started). */
    uint64_t tick_ns;
    /* The plant sent the state. */
    uint64_t state_sent_ns;
    /* The controller received the state (from the torque's `received_ns`). */
    uint64_t state_received_ns;
    /* The controller sent the torque. */
    uint64_t torque_sent_ns;
    /* The plant saw the torque. */
    uint64_t torque_seen_ns;
    /* The cycle's deadline (0 in lockstep, which has none). */
    uint64_t deadline_ns;
} hil_cycle_stamps_t;
HIL_CHECK_LAYOUT(hil_cycle_stamps_t, 48, 8);
HIL_CHECK_OFFSET(hil_cycle_stamps_t, tick_ns, 0); HIL_CHECK_OFFSET(hil_cycle_stamps_t, state_sent_ns, 8); HIL_CHECK_OFFSET(hil_cycle_stamps_t, state_received_ns, 16); HIL_CHECK_OFFSET(hil_cycle_stamps_t, torque_sent_ns, 24); HIL_CHECK_OFFSET(hil_cycle_stamps_t, torque_seen_ns, 32); HIL_CHECK_OFFSET(hil_cycle_stamps_t, deadline_ns, 40);

/* Measured joint state of cycle `seq`, what a real robot's encoders give (plant -> controller). */
typedef struct hil_state {
    uint64_t seq;
    uint64_t stamp_ns;
    /* Simulation time of this sample (s). */
    double t;
    uint32_t dof;
    /* [`plant_flags`] of the plant at this sample. */
    uint32_t flags;
    double q[7];
    double dq[7];
} hil_state_t;
HIL_CHECK_LAYOUT(hil_state_t, 144, 8);
HIL_CHECK_OFFSET(hil_state_t, seq, 0); HIL_CHECK_OFFSET(hil_state_t, stamp_ns, 8); HIL_CHECK_OFFSET(hil_state_t, t, 16); HIL_CHECK_OFFSET(hil_state_t, dof, 24); HIL_CHECK_OFFSET(hil_state_t, flags, 28); HIL_CHECK_OFFSET(hil_state_t, q, 32); HIL_CHECK_OFFSET(hil_state_t, dq, 88);

/* Torque command answering state `answers` (controller -> plant). */
typedef struct hil_torque {
    /* The state seq this torque answers; the plant rejects any other as stale. */
    uint64_t answers;
    /* When the controller sent it: the plant judges the deadline by this stamp. */
    uint64_t stamp_ns;
    /* When the controller received the state it answers (the first hop ends here). */
    uint64_t received_ns;
    /*
     * Identifies one controller incarnation (pid and start time); a new value after a
     * restart is how the plant knows a fresh controller took over.
     */
    uint64_t controller_id;
    uint32_t dof;
    /* [`torque_flags`] of the controller for this answer. */
    uint32_t flags;
    double u[7];
} hil_torque_t;
HIL_CHECK_LAYOUT(hil_torque_t, 96, 8);
HIL_CHECK_OFFSET(hil_torque_t, answers, 0); HIL_CHECK_OFFSET(hil_torque_t, stamp_ns, 8); HIL_CHECK_OFFSET(hil_torque_t, received_ns, 16); HIL_CHECK_OFFSET(hil_torque_t, controller_id, 24); HIL_CHECK_OFFSET(hil_torque_t, dof, 32); HIL_CHECK_OFFSET(hil_torque_t, flags, 36); HIL_CHECK_OFFSET(hil_torque_t, u, 40);

/*
 * Ground truth of cycle `seq` for evaluation only (plant -> monitor). The controller
 * must never subscribe to it.
 */
typedef struct hil_truth {
    uint64_t seq;
    uint64_t stamp_ns;
    double t;
    uint32_t dof;
    /* [`cycle_flags`] describing what happened in this cycle. */
    uint32_t flags;
    /* State sent -> answering torque sent (ns), for an on-time torque; 0 otherwise. */
    uint64_t latency_ns;
    hil_cycle_stamps_t stamps;
    /* True acceleration at (t_k, x_k) with the torque applied in this cycle. */
    double qdd[7];
    /* External disturbance d(t_k). */
    double disturbance[7];
    /* Torque the plant applied this cycle (accepted, held or zero when braked). */
    double applied_u[7];
    /*
     * The state sent this cycle, as the controller received it: the monitor records it
     * from here rather than subscribing to `state` (one subscriber less for the plant
     * to deliver to, and one receive less per cycle for the monitor).
     */
    hil_state_t state;
} hil_truth_t;
HIL_CHECK_LAYOUT(hil_truth_t, 400, 8);
HIL_CHECK_OFFSET(hil_truth_t, seq, 0); HIL_CHECK_OFFSET(hil_truth_t, stamp_ns, 8); HIL_CHECK_OFFSET(hil_truth_t, t, 16); HIL_CHECK_OFFSET(hil_truth_t, dof, 24); HIL_CHECK_OFFSET(hil_truth_t, flags, 28); HIL_CHECK_OFFSET(hil_truth_t, latency_ns, 32); HIL_CHECK_OFFSET(hil_truth_t, stamps, 40); HIL_CHECK_OFFSET(hil_truth_t, qdd, 88); HIL_CHECK_OFFSET(hil_truth_t, disturbance, 144); HIL_CHECK_OFFSET(hil_truth_t, applied_u, 200); HIL_CHECK_OFFSET(hil_truth_t, state, 256);

/* Controller telemetry answering state `seq` (controller -> monitor). */
typedef struct hil_telemetry {
    uint64_t seq;
    uint64_t stamp_ns;
    double t;
    /*
     * Messages this controller incarnation has sent, counting from 0: a gap means a
     * telemetry sample was lost (a gap in `seq` may only mean a skipped state).
     */
    uint64_t count;
    uint64_t controller_id;
    uint32_t dof;
    uint32_t _reserved;
    double qd[7];
    double e1[7];
    /* Disturbance estimate used in this torque. */
    double dhat[7];
    /* Observer's velocity estimate. */
    double xhat[7];
    /* f0(x_k) + B0(x_k) u_k: the nominal model's acceleration with this torque. */
    double nominal_acc[7];
    double u[7];
} hil_telemetry_t;
HIL_CHECK_LAYOUT(hil_telemetry_t, 384, 8);
HIL_CHECK_OFFSET(hil_telemetry_t, seq, 0); HIL_CHECK_OFFSET(hil_telemetry_t, stamp_ns, 8); HIL_CHECK_OFFSET(hil_telemetry_t, t, 16); HIL_CHECK_OFFSET(hil_telemetry_t, count, 24); HIL_CHECK_OFFSET(hil_telemetry_t, controller_id, 32); HIL_CHECK_OFFSET(hil_telemetry_t, dof, 40); HIL_CHECK_OFFSET(hil_telemetry_t, _reserved, 44); HIL_CHECK_OFFSET(hil_telemetry_t, qd, 48); HIL_CHECK_OFFSET(hil_telemetry_t, e1, 104); HIL_CHECK_OFFSET(hil_telemetry_t, dhat, 160); HIL_CHECK_OFFSET(hil_telemetry_t, xhat, 216); HIL_CHECK_OFFSET(hil_telemetry_t, nominal_acc, 272); HIL_CHECK_OFFSET(hil_telemetry_t, u, 328);

/* Truths of up to [`BATCH`] cycles (plant -> monitor, lockstep). */
typedef struct hil_truth_batch {
    /* Messages used, 1 to [`BATCH`]. */
    uint32_t len;
    uint32_t _reserved;
    hil_truth_t items[32];
} hil_truth_batch_t;
HIL_CHECK_LAYOUT(hil_truth_batch_t, 12808, 8);
HIL_CHECK_OFFSET(hil_truth_batch_t, len, 0); HIL_CHECK_OFFSET(hil_truth_batch_t, _reserved, 4); HIL_CHECK_OFFSET(hil_truth_batch_t, items, 8);

/* Telemetry of up to [`BATCH`] cycles (controller -> monitor, lockstep). */
typedef struct hil_telemetry_batch {
    /* Messages used, 1 to [`BATCH`]. */
    uint32_t len;
    uint32_t _reserved;
    hil_telemetry_t items[32];
} hil_telemetry_batch_t;
HIL_CHECK_LAYOUT(hil_telemetry_batch_t, 12296, 8);
HIL_CHECK_OFFSET(hil_telemetry_batch_t, len, 0); HIL_CHECK_OFFSET(hil_telemetry_batch_t, _reserved, 4); HIL_CHECK_OFFSET(hil_telemetry_batch_t, items, 8);

/*
 * Something worth recording that is not a per-cycle sample: plant safety reactions,
 * injected faults, process announcements (any process -> monitor).
 */
typedef struct hil_event {
    /* Plant cycle the event refers to (or the last one the sender saw). */
    uint64_t seq;
    uint64_t stamp_ns;
    double t;
    /* [`EventKind`] as u32. */
    uint32_t kind;
    /* [`Process`] that raised it, as u32. */
    uint32_t source;
    /* Kind-specific number (e.g. a count, a pid, a duration in ns). */
    uint64_t value;
} hil_event_t;
HIL_CHECK_LAYOUT(hil_event_t, 40, 8);
HIL_CHECK_OFFSET(hil_event_t, seq, 0); HIL_CHECK_OFFSET(hil_event_t, stamp_ns, 8); HIL_CHECK_OFFSET(hil_event_t, t, 16); HIL_CHECK_OFFSET(hil_event_t, kind, 24); HIL_CHECK_OFFSET(hil_event_t, source, 28); HIL_CHECK_OFFSET(hil_event_t, value, 32);

/* Start-up and liveness announcements on the `control` service. */
typedef struct hil_announce {
    /* [`Process`] as u32. */
    uint32_t process;
    /* [`AnnounceKind`] as u32. */
    uint32_t kind;
    uint32_t pid;
    /* [`crate::CONTRACT_VERSION`] of the sender: a peer of another contract is refused. */
    uint32_t contract;
    uint64_t instance_id;
    uint64_t stamp_ns;
    /* For `RunEnd`: the last cycle the plant ran. */
    uint64_t cycles;
} hil_announce_t;
HIL_CHECK_LAYOUT(hil_announce_t, 40, 8);
HIL_CHECK_OFFSET(hil_announce_t, process, 0); HIL_CHECK_OFFSET(hil_announce_t, kind, 4); HIL_CHECK_OFFSET(hil_announce_t, pid, 8); HIL_CHECK_OFFSET(hil_announce_t, contract, 12); HIL_CHECK_OFFSET(hil_announce_t, instance_id, 16); HIL_CHECK_OFFSET(hil_announce_t, stamp_ns, 24); HIL_CHECK_OFFSET(hil_announce_t, cycles, 32);

#endif /* HIL_CONTRACT_H */
