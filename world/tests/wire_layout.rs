//! Pins the wire layout: a failure here means a protocol bump (PROTOCOL_VERSION and every
//! `type_name`), not a test edit. Also checks there is no implicit padding.
use std::mem::{align_of, offset_of, size_of};

use swarm_world::protocol::{Command, Control, Neighbour, SenseFrame, TickReport, MAX_NEIGHBOURS};

#[test]
fn neighbour_layout_is_pinned() {
    assert_eq!((size_of::<Neighbour>(), align_of::<Neighbour>()), (32, 8));
    assert_eq!(offset_of!(Neighbour, relative_position_m), 8);
}

#[test]
fn sense_frame_layout_is_pinned() {
    assert_eq!(MAX_NEIGHBOURS, 255);
    assert_eq!(offset_of!(SenseFrame, tick), 0);
    assert_eq!(offset_of!(SenseFrame, sim_time_s), 8);
    assert_eq!(offset_of!(SenseFrame, world_send_ns), 16);
    assert_eq!(offset_of!(SenseFrame, own_position_m), 24);
    assert_eq!(offset_of!(SenseFrame, drone), 48);
    assert_eq!(offset_of!(SenseFrame, neighbour_count), 52);
    assert_eq!(offset_of!(SenseFrame, neighbours_dropped), 56);
    assert_eq!(offset_of!(SenseFrame, flags), 60);
    assert_eq!(offset_of!(SenseFrame, neighbours), 64);
    // 64-byte header + 255 neighbours, no trailing padding.
    assert_eq!(size_of::<SenseFrame>(), 64 + 255 * 32);
    assert_eq!(align_of::<SenseFrame>(), 8);
}

#[test]
fn command_layout_is_pinned() {
    assert_eq!(offset_of!(Command, tick), 0);
    assert_eq!(offset_of!(Command, velocity_mps), 8);
    assert_eq!(offset_of!(Command, bend_m), 32);
    assert_eq!(offset_of!(Command, drone), 56);
    assert_eq!(offset_of!(Command, status), 60);
    assert_eq!(offset_of!(Command, agent_receive_ns), 64);
    assert_eq!(offset_of!(Command, agent_done_ns), 72);
    assert_eq!(offset_of!(Command, alpha_mps), 80);
    assert_eq!(offset_of!(Command, slack), 88);
    assert_eq!(offset_of!(Command, token), 96);
    // Protocol 3: the later bends of a k-bend path and their count, then explicit padding.
    assert_eq!(offset_of!(Command, later_bends_m), 112);
    assert_eq!(offset_of!(Command, bend_count), 184);
    assert_eq!(offset_of!(Command, _reserved), 188);
    assert_eq!((size_of::<Command>(), align_of::<Command>()), (192, 8));
}

#[test]
fn report_and_control_layouts_are_pinned() {
    assert_eq!((size_of::<TickReport>(), align_of::<TickReport>()), (72, 8));
    assert_eq!(offset_of!(TickReport, min_separation_m), 32);
    assert_eq!(offset_of!(TickReport, makespan_ns), 48);
    assert_eq!(offset_of!(TickReport, token), 56);
    assert_eq!((size_of::<Control>(), align_of::<Control>()), (56, 8));
    assert_eq!(offset_of!(Control, tick), 16);
    assert_eq!(offset_of!(Control, token), 24);
    assert_eq!(offset_of!(Control, agent_token), 40);
}

#[test]
fn sense_frame_has_no_velocity_field() {
    // The paper's drones sense positions only. The layout above lists every field; this
    // checks by name through Debug output that nothing velocity-like was added.
    let text = format!("{:?}", SenseFrame::empty(0));
    assert!(
        !text.contains("velocity"),
        "SenseFrame must not carry velocities: {text}"
    );
}
