//! The wire types' layout as data (`swarm protocol --layout`): sizes, alignments, iceoryx2
//! type names and every field's offset, size and type, taken from the compiler
//! (`offset_of!`, `size_of`, `type_name`), so a mirror in another language (the Python SDK's
//! ctypes structures) is checked against the real thing and cannot drift unnoticed.
use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;

use super::{
    Command, Control, Neighbour, SenseFrame, TickReport, FRAME_ARRIVED, FRAME_STOP, HELLO_TICK,
    MAX_DRONES, MAX_LATER_BENDS, MAX_NEIGHBOURS, PROTOCOL_VERSION, STATUS_BEND, STATUS_INFEASIBLE,
    STATUS_NO_PATH, STATUS_SLACK, STATUS_SOLVER_FAILED, STATUS_STRAIGHT,
};

/// One field of a wire type.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FieldLayout {
    /// Field name as in the Rust struct.
    pub name: &'static str,
    /// Byte offset from the start of the struct.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// Rust type, module paths removed (`u64`, `[f64; 3]`, `[Neighbour; 255]`).
    #[serde(rename = "type")]
    pub ty: String,
}

/// One wire type.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TypeLayout {
    /// Rust name of the struct.
    pub name: &'static str,
    /// The iceoryx2 type name (`#[type_name]`): a mirror must declare exactly this.
    pub type_name: &'static str,
    /// `size_of`, bytes.
    pub size: usize,
    /// `align_of`, bytes.
    pub alignment: usize,
    /// Every field, in declaration order.
    pub fields: Vec<FieldLayout>,
}

/// Everything `swarm protocol --layout` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolLayout {
    /// The protocol these layouts belong to ([`PROTOCOL_VERSION`]).
    pub protocol_version: u32,
    /// The wire types.
    pub types: Vec<TypeLayout>,
    /// The constants a mirror needs (flags, status bits, limits), by Rust name.
    pub constants: BTreeMap<&'static str, u64>,
    /// The service names an agent opens, for drone 0 (`sense(0)`, `cmd(0)`, `wake`).
    pub services: BTreeMap<&'static str, String>,
}

fn short_type_name<F>() -> String {
    // `swarm_world::protocol::wire::Neighbour` → `Neighbour`, inside arrays too.
    let full = std::any::type_name::<F>();
    let mut out = String::with_capacity(full.len());
    for (k, part) in full.split("::").enumerate() {
        if k > 0 {
            // Drop the path segment written so far (back to the last delimiter).
            let keep = out
                .rfind(|c: char| !(c.is_alphanumeric() || c == '_'))
                .map_or(0, |p| p + 1);
            out.truncate(keep);
        }
        out.push_str(part);
    }
    out
}

fn field<T, F>(name: &'static str, offset: usize, _get: fn(&T) -> &F) -> FieldLayout {
    FieldLayout {
        name,
        offset,
        size: size_of::<F>(),
        ty: short_type_name::<F>(),
    }
}

macro_rules! fields {
    ($t:ty: $($f:ident),+ $(,)?) => {
        vec![$(field(stringify!($f), offset_of!($t, $f), |v: &$t| &v.$f)),+]
    };
}

fn layout<T: ZeroCopySend>(name: &'static str, fields: Vec<FieldLayout>) -> TypeLayout {
    // SAFETY: `type_name` only returns the `#[type_name]` string (the one iceoryx2 uses via
    // its blanket `TypeName` impl); it has no precondition.
    #[allow(unsafe_code)]
    let type_name = unsafe { <T as ZeroCopySend>::type_name() };
    TypeLayout {
        name,
        type_name,
        size: size_of::<T>(),
        alignment: align_of::<T>(),
        fields,
    }
}

/// The layout of every fixed-size wire type.
pub fn wire_layouts() -> Vec<TypeLayout> {
    vec![
        layout::<Neighbour>(
            "Neighbour",
            fields!(Neighbour: id, _reserved, relative_position_m),
        ),
        layout::<SenseFrame>(
            "SenseFrame",
            fields!(SenseFrame: tick, sim_time_s, world_send_ns, own_position_m, drone,
                neighbour_count, neighbours_dropped, flags, neighbours),
        ),
        layout::<Command>(
            "Command",
            fields!(Command: tick, velocity_mps, bend_m, drone, status, agent_receive_ns,
                agent_done_ns, alpha_mps, slack, token, later_bends_m, bend_count, _reserved),
        ),
        layout::<TickReport>(
            "TickReport",
            fields!(TickReport: tick, kind, live, arrived, lost, collisions_drone_drone,
                collisions_drone_obstacle, min_separation_m, min_obstacle_clearance_m,
                makespan_ns, token),
        ),
        layout::<Control>(
            "Control",
            fields!(Control: kind, drone, pid, _reserved, tick, token, agent_token),
        ),
    ]
}

/// The wire types and the constants of the protocol.
pub fn protocol_layout() -> ProtocolLayout {
    ProtocolLayout {
        protocol_version: PROTOCOL_VERSION,
        types: wire_layouts(),
        constants: BTreeMap::from([
            ("MAX_NEIGHBOURS", MAX_NEIGHBOURS as u64),
            ("MAX_DRONES", MAX_DRONES as u64),
            ("MAX_LATER_BENDS", MAX_LATER_BENDS as u64),
            ("HELLO_TICK", HELLO_TICK),
            ("FRAME_STOP", u64::from(FRAME_STOP)),
            ("FRAME_ARRIVED", u64::from(FRAME_ARRIVED)),
            ("STATUS_STRAIGHT", u64::from(STATUS_STRAIGHT)),
            ("STATUS_BEND", u64::from(STATUS_BEND)),
            ("STATUS_NO_PATH", u64::from(STATUS_NO_PATH)),
            ("STATUS_INFEASIBLE", u64::from(STATUS_INFEASIBLE)),
            ("STATUS_SLACK", u64::from(STATUS_SLACK)),
            ("STATUS_SOLVER_FAILED", u64::from(STATUS_SOLVER_FAILED)),
        ]),
        services: BTreeMap::from([
            ("sense(0)", name(super::sense(0))),
            ("cmd(0)", name(super::cmd(0))),
            ("wake(0)", name(super::wake(0))),
            ("tick(0)", name(super::tick(0))),
        ]),
    }
}

fn name(n: Result<iceoryx2::prelude::ServiceName, super::ServiceNameError>) -> String {
    // The names of drone 0 are valid by construction (the services tests build them).
    n.map_or_else(|e| format!("<{e}>"), |n| n.as_str().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_listed_and_the_fields_tile_the_type() {
        // The wire types have no implicit padding, so the listed fields must cover every
        // byte in order: a field missing from `fields!` leaves a gap and fails here.
        for t in wire_layouts() {
            let mut end = 0;
            for f in &t.fields {
                assert_eq!(
                    f.offset, end,
                    "{}.{} does not follow the field before",
                    t.name, f.name
                );
                end = f.offset + f.size;
            }
            assert_eq!(end, t.size, "{}: fields do not reach the end", t.name);
            assert!(t.type_name.starts_with(&format!("swarm.{}.v", t.name)));
        }
    }

    #[test]
    fn field_types_are_short_rust_names() {
        let types = wire_layouts();
        let frame = types.iter().find(|t| t.name == "SenseFrame").unwrap();
        let ty = |n: &str| {
            frame
                .fields
                .iter()
                .find(|f| f.name == n)
                .unwrap()
                .ty
                .clone()
        };
        assert_eq!(ty("tick"), "u64");
        assert_eq!(ty("own_position_m"), "[f64; 3]");
        assert_eq!(ty("neighbours"), "[Neighbour; 255]");
        assert_eq!(frame.type_name, "swarm.SenseFrame.v1");
        assert_eq!((frame.size, frame.alignment), (8224, 8));
    }
}
