//! The wire format's round trips, sizes and damaged frames.

use super::*;
use ipc_types::messages::{AnnounceKind, EventKind, Process, torque_flags};

fn lanes_of(seed: f64, dof: usize) -> [f64; MAX_DOF] {
    let mut j = [0.0; MAX_DOF];
    for (i, v) in j.iter_mut().enumerate().take(dof) {
        // Values whose bits matter: a sign, a subnormal, a fraction with all mantissa bits.
        *v = match i {
            0 => -seed,
            1 => f64::MIN_POSITIVE / 3.0,
            _ => seed / (i as f64 + 0.1),
        };
    }
    j
}

fn roundtrip(frame: Frame, departure: u64, arrival: u64) -> Frame {
    let bytes = encode(&frame, Side::Controller, departure);
    let (side, back) = decode(&bytes, arrival).unwrap();
    assert_eq!(side, Side::Controller);
    back
}

#[test]
fn every_payload_survives_bit_for_bit_with_its_stamps_moved_to_the_receivers_clock() {
    // The sender's clock is 1 s ahead of the receiver's: the frame left at 5 s on its
    // clock and arrived at 4 s on ours, so every stamp moves by -1 s.
    let (departure, arrival) = (5_000_000_000, 4_000_000_000);
    let dof = 2;
    let state = State {
        seq: 41,
        stamp_ns: departure - 30_000,
        t: 0.041,
        dof: dof as u32,
        flags: 1,
        q: lanes_of(0.3, dof),
        dq: lanes_of(1.7, dof),
    };
    let Frame::State(back) = roundtrip(Frame::State(state), departure, arrival) else {
        panic!("not a state");
    };
    assert_eq!(back.stamp_ns, arrival - 30_000);
    assert_eq!(
        State {
            stamp_ns: state.stamp_ns,
            ..back
        },
        state
    );
    for (a, b) in back.q.iter().zip(&state.q) {
        assert_eq!(a.to_bits(), b.to_bits());
    }

    let torque = Torque {
        answers: 41,
        stamp_ns: departure - 2_000,
        received_ns: departure - 9_000,
        controller_id: 0xdead_beef_0000_0001,
        dof: 7,
        flags: torque_flags::HOST_STALL,
        u: lanes_of(47.5, 7),
    };
    let Frame::Torque {
        torque: back,
        residence_ns,
    } = roundtrip(
        Frame::Torque {
            torque,
            residence_ns: 12_345,
        },
        departure,
        arrival,
    )
    else {
        panic!("not a torque");
    };
    assert_eq!(residence_ns, 12_345);
    assert_eq!(back.stamp_ns, arrival - 2_000);
    assert_eq!(back.received_ns, arrival - 9_000);
    assert_eq!(back.u, torque.u);
    assert_eq!(back.flags, torque_flags::HOST_STALL);

    let telemetry = Telemetry {
        seq: 41,
        stamp_ns: departure,
        t: 0.041,
        count: 40,
        controller_id: 3,
        dof: 1,
        _reserved: 0,
        qd: lanes_of(1.0, 1),
        e1: lanes_of(2.0, 1),
        dhat: lanes_of(3.0, 1),
        xhat: lanes_of(4.0, 1),
        nominal_acc: lanes_of(5.0, 1),
        u: lanes_of(6.0, 1),
    };
    let back = roundtrip(Frame::Telemetry(telemetry), departure, arrival);
    assert_eq!(
        back,
        Frame::Telemetry(Telemetry {
            stamp_ns: arrival,
            ..telemetry
        })
    );

    let event = Event {
        seq: 9,
        stamp_ns: departure + 7,
        t: 0.009,
        kind: EventKind::BrakeEngaged as u32,
        source: Process::Plant as u32,
        value: 11,
    };
    assert_eq!(
        roundtrip(Frame::Event(event), departure, arrival),
        Frame::Event(Event {
            stamp_ns: arrival + 7,
            ..event
        })
    );
    let announce = Announce {
        process: Process::Controller as u32,
        kind: AnnounceKind::Hello as u32,
        pid: 77,
        contract: ipc_types::CONTRACT_VERSION,
        instance_id: 5,
        stamp_ns: departure - 3_000_000_000,
        cycles: 0,
    };
    assert_eq!(
        roundtrip(Frame::Announce(announce), departure, arrival),
        Frame::Announce(Announce {
            stamp_ns: arrival - 3_000_000_000,
            ..announce
        })
    );
    let hello = Hello {
        wire_version: WIRE_VERSION,
        heard_peer: true,
        identity: Identity {
            run_id: "run-1".into(),
            contract: 3,
            instance_id: 1,
            mode: 1,
            dof: 2,
            rate_hz: 1000.0,
            cycles: 40_000,
        },
    };
    assert_eq!(
        roundtrip(Frame::Hello(hello.clone()), 0, 0),
        Frame::Hello(hello)
    );
}

#[test]
fn frames_are_compact_and_zero_stamps_stay_zero() {
    let state = State {
        dof: 2,
        ..State::default()
    };
    let bytes = encode(&Frame::State(state), Side::Plant, 100);
    // Header 2, seq 8, stamp 8, t 8, dof 4, flags 4, two joints of q and dq 32.
    assert_eq!(bytes.len(), 66);
    assert!(bytes.len() < size_of::<State>() / 2);
    let (side, back) = decode(&bytes, 999).unwrap();
    assert_eq!(side, Side::Plant);
    assert_eq!(back, Frame::State(state));
}

#[test]
fn damaged_frames_are_errors_not_panics() {
    let bytes = encode(&Frame::Event(Event::default()), Side::Plant, 1_000_000_000);
    for cut in 0..bytes.len() {
        assert_eq!(decode(&bytes[..cut], 0), Err(WireError::Truncated), "{cut}");
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(decode(&longer, 0), Err(WireError::TrailingBytes(1)));
    let mut unknown = bytes.clone();
    unknown[0] = 99;
    assert_eq!(decode(&unknown, 0), Err(WireError::UnknownKind(99)));
    unknown[0] = bytes[0];
    unknown[1] = 7;
    assert_eq!(decode(&unknown, 0), Err(WireError::UnknownSide(7)));
    // A malformed dof beyond the arrays is carried, not trusted for lanes.
    let torque = Torque {
        dof: 1000,
        ..Torque::default()
    };
    let (_, back) = decode(
        &encode(
            &Frame::Torque {
                torque,
                residence_ns: NO_RESIDENCE,
            },
            Side::Controller,
            5,
        ),
        5,
    )
    .unwrap();
    assert!(matches!(back, Frame::Torque { torque, .. } if torque.dof == 1000));
}

/// The bridge puts a torque's stamps on the plant's clock, so the plant's ordering
/// checks (docs/CONTRACT.md, impossible stamps) hold across hosts: whatever the offset
/// between the two clocks, an honest torque arrives with state sent <= received <= sent
/// <= seen, because the controller side's part of the round trip (received to the
/// torque's departure) is a part of the plant side's (state sent to torque arrival).
#[test]
fn a_torque_across_hosts_keeps_its_stamps_in_order_on_the_plants_clock() {
    use ipc_types::messages::{CycleStamps, StampFault};
    // The controller host's clock reads 3 s behind the plant host's, or 7 s ahead.
    for controller_minus_plant in [-3_000_000_000_i64, 7_000_000_000] {
        let on_controller = |plant_ns: u64| plant_ns.checked_add_signed(controller_minus_plant);
        let sent = 10_000_000_000; // The plant sends the state (plant clock).
        // Its bridge forwards it 5 us later; 40 us on the wire each way; the
        // controller takes it 2 us after its bridge and answers 10 us later; its
        // bridge sends the torque 3 us after that.
        let state_departure = sent + 5_000;
        let received = on_controller(state_departure + 40_000 + 2_000).unwrap();
        let torque_sent = received + 10_000;
        let torque_departure = torque_sent + 3_000;
        // On the plant's clock: back at its bridge after the controller side's 15 us.
        let arrival = state_departure + 40_000 + 15_000 + 40_000;
        let torque = Torque {
            answers: 1,
            stamp_ns: torque_sent,
            received_ns: received,
            dof: 1,
            ..Torque::default()
        };
        let frame = Frame::Torque {
            torque,
            residence_ns: NO_RESIDENCE,
        };
        let Frame::Torque { torque: back, .. } = roundtrip(frame, torque_departure, arrival) else {
            panic!("not a torque");
        };
        let stamps = |back: &Torque| CycleStamps {
            state_sent_ns: sent,
            state_received_ns: back.received_ns,
            torque_sent_ns: back.stamp_ns,
            torque_seen_ns: arrival + 1_000,
            ..CycleStamps::default()
        };
        assert_eq!(
            stamps(&back).answer_fault(),
            None,
            "{controller_minus_plant}: {back:?}"
        );
        assert!(back.received_ns > sent && back.stamp_ns <= arrival);
        // An unset stamp is still caught: zero crosses as zero.
        let unset = Frame::Torque {
            torque: Torque {
                received_ns: 0,
                ..torque
            },
            residence_ns: NO_RESIDENCE,
        };
        let Frame::Torque { torque: back, .. } = roundtrip(unset, torque_departure, arrival) else {
            panic!("not a torque");
        };
        assert_eq!(stamps(&back).answer_fault(), Some(StampFault::Zero));
    }
}

/// The frames' bytes are pinned: these are what the hand-written encoder of wire version
/// 1 produced, so a change of the contract's declarations or of the codec that would
/// make two bridges of the same wire version disagree fails here.
#[test]
fn the_bytes_of_wire_version_1_are_unchanged() {
    let j = [0.5, -1.25, 3.0, 0.0, 0.0, 0.0, 0.0];
    let frames = [
        Frame::State(State {
            seq: 41,
            stamp_ns: 999_000,
            t: 0.041,
            dof: 2,
            flags: 1,
            q: j,
            dq: j,
        }),
        Frame::Torque {
            torque: Torque {
                answers: 41,
                stamp_ns: 1_000_500,
                received_ns: 0,
                controller_id: 0xdead_beef,
                dof: 3,
                flags: 1,
                u: j,
            },
            residence_ns: 12_345,
        },
        Frame::Telemetry(Telemetry {
            seq: 41,
            stamp_ns: 1_000_000,
            t: 0.041,
            count: 40,
            controller_id: 3,
            dof: 1,
            _reserved: 0,
            qd: j,
            e1: j,
            dhat: j,
            xhat: j,
            nominal_acc: j,
            u: j,
        }),
        Frame::Event(Event {
            seq: 9,
            stamp_ns: 1_000_007,
            t: 0.009,
            kind: 1,
            source: 1,
            value: 11,
        }),
        Frame::Announce(Announce {
            process: 2,
            kind: 1,
            pid: 77,
            contract: 5,
            instance_id: 5,
            stamp_ns: 2,
            cycles: 0,
        }),
    ];
    let golden = [
        "0301290000000000000018fcffffffffffffcba145b6f3fda43f0200000001000000000000000000e03f\
         000000000000f4bf000000000000e03f000000000000f4bf",
        "04012900000000000000f4010000000000000000000000000080efbeadde000000000300000001000000\
         000000000000e03f000000000000f4bf000000000000084039300000",
        "050129000000000000000000000000000000cba145b6f3fda43f28000000000000000300000000000000\
         0100000000000000000000000000e03f000000000000e03f000000000000e03f000000000000e03f0000\
         00000000e03f000000000000e03f",
        "0601090000000000000007000000000000003bdf4f8d976e823f01000000010000000b00000000000000",
        "070102000000010000004d000000050000000500000000000000c2bdf0ffffffffff0000000000000000",
    ];
    for (frame, golden) in frames.iter().zip(golden) {
        let bytes = encode(frame, Side::Controller, 1_000_000);
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, golden, "{frame:?}");
        // Lanes beyond `dof` are not carried; what is carried reads back the same.
        let (_, back) = decode(&bytes, 1_000_000).unwrap();
        assert_eq!(encode(&back, Side::Controller, 1_000_000), bytes);
    }
}
