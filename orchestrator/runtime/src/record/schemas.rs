//! The JSON schemas registered in `recording.mcap` (encoding `jsonschema`, messages `json`).
//!
//! Each schema describes exactly what the recorder writes on its topic, so a generic MCAP tool
//! (Foxglove, `mcap info`, Python) can show field names and types. `foxglove.SceneUpdate` is
//! Foxglove's well-known schema name: Foxglove recognises it by name, and the schema below
//! spells out the subset of its fields this recorder fills.
use serde_json::{json, Value};

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": description })
}

fn vec3(description: &str) -> Value {
    json!({
        "type": "array",
        "items": { "type": "number" },
        "minItems": 3,
        "maxItems": 3,
        "description": description
    })
}

fn nullable(mut schema: Value) -> Value {
    if let Some(obj) = schema.as_object_mut() {
        let ty = obj.remove("type").unwrap_or(json!("object"));
        obj.insert("type".into(), json!([ty, "null"]));
    }
    schema
}

fn command_record() -> Value {
    json!({
        "type": "object",
        "description": "The command the world applied",
        "properties": {
            "velocity_mps": vec3("Velocity as commanded (before clamping), m/s"),
            "bend_m": vec3("Bend point S, metres"),
            "status": integer("STATUS_* bits of the command"),
            "alpha_mps": number("Speed along the planned direction, m/s"),
            "slack": number("Slack of the VR-ORCA QP (0 when feasible)"),
            "later_bends_m": {
                "type": "array",
                "description": "The bends after bend_m of a k-bend path (S2, S3, S4), metres; the first bend_count - 1 are meaningful, the rest 0",
                "items": vec3("A bend, metres"),
                "minItems": 3,
                "maxItems": 3
            },
            "bend_count": integer("Bends of the planned path (0 straight or no path, 1 to 4)")
        },
        "required": ["velocity_mps", "bend_m", "status", "alpha_mps", "slack", "later_bends_m", "bend_count"]
    })
}

/// Schema `swarm.TickRecord` on `/world/tick`: the world's whole record of one tick (the
/// serde form of `swarm_world::protocol::TickRecord`).
pub fn tick_record() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "swarm.TickRecord",
        "description": "Everything the world knows about one tick (ground truth)",
        "type": "object",
        "properties": {
            "tick": integer("Tick number"),
            "sim_time_s": number("Simulated time at the start of the tick, seconds"),
            "drones": {
                "type": "array",
                "description": "Every drone, in id order",
                "items": {
                    "type": "object",
                    "properties": {
                        "position_m": vec3("Position at the start of the tick, metres"),
                        "velocity_mps": vec3("Velocity flown during the tick, m/s"),
                        "status": integer("0 flying, 1 arrived, 2 lost, 3 removed, 4 crashed"),
                        "command": nullable(command_record()),
                        "sensed": integer("Neighbours sensed this tick"),
                        "neighbours": {
                            "type": "array",
                            "description": "[id, [dx, dy, dz]] relative positions, nearest first",
                            "items": {
                                "type": "array",
                                "prefixItems": [ { "type": "integer" }, vec3("Relative position, metres") ]
                            }
                        },
                        "timestamps_ns": {
                            "type": "array",
                            "items": { "type": "integer" },
                            "minItems": 4,
                            "maxItems": 4,
                            "description": "Monotonic ns: world send, agent receive, agent done, world receive (0 = none)"
                        }
                    },
                    "required": ["position_m", "velocity_mps", "status", "command", "sensed", "neighbours", "timestamps_ns"]
                }
            },
            "events": {
                "type": "array",
                "description": "World events of this tick, tagged by `event`",
                "items": { "type": "object", "description": "one event, externally tagged: {\"separation_loss\": {...}}", "minProperties": 1, "maxProperties": 1 }
            },
            "world_step_ns": integer("World step (integrate + checks) duration, ns"),
            "makespan_ns": integer("Wall time of the tick's policy phase, ns"),
            "min_separation_m": { "type": ["number", "null"], "description": "Smallest centre distance between two airborne drones after the step, metres (null = infinite: fewer than two)" },
            "min_obstacle_clearance_m": { "type": ["number", "null"], "description": "Smallest drone-obstacle clearance after the step, metres (null = infinite: no obstacles)" }
        },
        "required": ["tick", "sim_time_s", "drones", "events", "world_step_ns"]
    })
}

/// Schema `swarm.SenseFrame` on `/drone/<i>/sense`: what drone i's sensor gave it.
pub fn sense() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "swarm.SenseFrame",
        "description": "One drone's sense frame: its own position and the neighbours it sensed (no velocities)",
        "type": "object",
        "properties": {
            "tick": integer("Tick number"),
            "sim_time_s": number("Simulated time, seconds"),
            "drone": integer("Drone id"),
            "status": { "type": "string", "enum": ["flying", "arrived", "lost", "removed", "crashed", "unknown"] },
            "position_m": vec3("Own position, metres"),
            "sensed": integer("Number of neighbours sensed"),
            "neighbours": {
                "type": "array",
                "description": "Sensed neighbours, nearest first",
                "items": {
                    "type": "object",
                    "properties": {
                        "id": integer("Neighbour id"),
                        "relative_m": vec3("Neighbour position relative to this drone, metres"),
                        "distance_m": number("Centre distance, metres")
                    },
                    "required": ["id", "relative_m", "distance_m"]
                }
            }
        },
        "required": ["tick", "sim_time_s", "drone", "status", "position_m", "sensed", "neighbours"]
    })
}

/// Schema `swarm.Command` on `/drone/<i>/command`: the command the world applied to drone i.
pub fn command() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "swarm.Command",
        "description": "The command the world applied to one drone this tick (null when none arrived)",
        "type": "object",
        "properties": {
            "tick": integer("Tick number"),
            "sim_time_s": number("Simulated time, seconds"),
            "drone": integer("Drone id"),
            "status": { "type": "string", "enum": ["flying", "arrived", "lost", "removed", "crashed", "unknown"] },
            "received": { "type": "boolean", "description": "A command for this tick arrived in time" },
            "flown_velocity_mps": vec3("Velocity flown during the tick, m/s"),
            "speed_mps": number("Norm of the flown velocity, m/s"),
            "command": nullable(command_record())
        },
        "required": ["tick", "sim_time_s", "drone", "status", "received", "flown_velocity_mps", "speed_mps", "command"]
    })
}

/// Schema `swarm.Event` on `/world/events`: a world event or an orchestrator event.
pub fn event() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "swarm.Event",
        "description": "Something that happened at a tick: world events (separation loss, arrival, ...) and orchestrator events (faults, latency summaries)",
        "type": "object",
        "properties": {
            "tick": integer("Tick number"),
            "sim_time_s": number("Simulated time, seconds"),
            "source": { "type": "string", "enum": ["world", "orchestrator"] },
            "kind": { "type": "string", "description": "Event kind, e.g. separation_loss, arrived, crashed, agent_lost, fault.kill" },
            "payload": { "description": "Event details: the world event's fields (e.g. {a, b, distance_m} for separation_loss), or the orchestrator's JSON" }
        },
        "required": ["tick", "sim_time_s", "source", "kind", "payload"]
    })
}

/// Schema `swarm.Timing` on `/timing`: the world step and each drone's timestamps.
pub fn timing() -> Value {
    let stage = |d: &str| json!({ "type": ["integer", "null"], "minimum": 0, "description": d });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "swarm.Timing",
        "description": "Per-tick timing: world step and per-drone monotonic timestamps (ns). Stages: transport_out = world send -> agent receive, compute = agent receive -> agent done, transport_back = agent done -> world receive, round_trip = world send -> world receive (null when not stamped; an in-process run stamps only compute)",
        "type": "object",
        "properties": {
            "tick": integer("Tick number"),
            "sim_time_s": number("Simulated time, seconds"),
            "world_step_ns": integer("World step (integrate + checks) duration, ns"),
            "makespan_ns": integer("Wall time of the tick's policy phase (first frame out to last command in), ns"),
            "max_transport_out_ns": stage("Slowest frame delivery this tick, ns"),
            "max_compute_ns": stage("Slowest agent compute this tick, ns"),
            "max_transport_back_ns": stage("Slowest command delivery this tick, ns"),
            "max_round_trip_ns": stage("Slowest round trip this tick, ns"),
            "drones": {
                "type": "array",
                "description": "Per drone (empty when per-drone topics are disabled)",
                "items": {
                    "type": "object",
                    "properties": {
                        "drone": integer("Drone id"),
                        "world_send_ns": integer("World published the sense frame (monotonic ns, 0 = none)"),
                        "agent_recv_ns": integer("Agent received it"),
                        "agent_done_ns": integer("Agent published its command"),
                        "world_recv_ns": integer("World received the command"),
                        "transport_out_ns": stage("world send -> agent receive"),
                        "compute_ns": stage("agent receive -> agent done"),
                        "transport_back_ns": stage("agent done -> world receive"),
                        "round_trip_ns": stage("world send -> world receive")
                    },
                    "required": ["drone", "world_send_ns", "agent_recv_ns", "agent_done_ns", "world_recv_ns"]
                }
            }
        },
        "required": ["tick", "sim_time_s", "world_step_ns", "drones"]
    })
}

fn fg_time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": { "sec": { "type": "integer", "minimum": 0 }, "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } }
    })
}

fn fg_vector3(description: &str) -> Value {
    json!({
        "title": "foxglove.Vector3",
        "type": "object",
        "description": description,
        "properties": { "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } },
        "required": ["x", "y", "z"]
    })
}

/// `foxglove.FrameTransforms`: one frame per drone per tick.
pub fn frame_transforms() -> Value {
    let quaternion = json!({
        "title": "foxglove.Quaternion",
        "type": "object",
        "properties": {
            "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" }, "w": { "type": "number" }
        },
        "required": ["x", "y", "z", "w"]
    });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "foxglove.FrameTransforms",
        "description": "The frame drone/<i> of every drone in the world frame",
        "type": "object",
        "properties": {
            "transforms": {
                "type": "array",
                "items": {
                    "title": "foxglove.FrameTransform",
                    "type": "object",
                    "properties": {
                        "timestamp": fg_time("Log time of the tick"),
                        "parent_frame_id": { "type": "string", "description": "world" },
                        "child_frame_id": { "type": "string", "description": "drone/<i>" },
                        "translation": fg_vector3("Drone position in the world frame, m"),
                        "rotation": quaternion
                    },
                    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]
                }
            }
        },
        "required": ["transforms"]
    })
}

fn fg_color() -> Value {
    json!({
        "title": "foxglove.Color",
        "type": "object",
        "description": "RGBA colour, each component in 0..1",
        "properties": {
            "r": { "type": "number" }, "g": { "type": "number" }, "b": { "type": "number" }, "a": { "type": "number" }
        },
        "required": ["r", "g", "b", "a"]
    })
}

fn fg_pose() -> Value {
    json!({
        "title": "foxglove.Pose",
        "type": "object",
        "properties": {
            "position": fg_vector3("Position in 3-D space"),
            "orientation": {
                "title": "foxglove.Quaternion",
                "type": "object",
                "properties": {
                    "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" }, "w": { "type": "number" }
                },
                "required": ["x", "y", "z", "w"]
            }
        },
        "required": ["position", "orientation"]
    })
}

fn fg_primitive(title: &str, extra: Value, required: &[&str]) -> Value {
    let mut properties = json!({ "pose": fg_pose(), "color": fg_color() });
    if let (Some(p), Some(e)) = (properties.as_object_mut(), extra.as_object()) {
        for (k, v) in e {
            p.insert(k.clone(), v.clone());
        }
    }
    json!({ "title": title, "type": "object", "properties": properties, "required": required })
}

fn array_of(items: Value, description: &str) -> Value {
    json!({ "type": "array", "items": items, "description": description })
}

/// Schema `foxglove.SceneUpdate` on `/scene` (Foxglove's well-known 3-D scene schema; the
/// fields below are the ones Foxglove defines for the primitives this recorder uses).
pub fn scene_update() -> Value {
    let point3 = json!({
        "title": "foxglove.Point3",
        "type": "object",
        "properties": { "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } },
        "required": ["x", "y", "z"]
    });
    let sphere = fg_primitive(
        "foxglove.SpherePrimitive",
        json!({ "size": fg_vector3("Size (diameter) along each axis") }),
        &["pose", "size", "color"],
    );
    let cube = fg_primitive(
        "foxglove.CubePrimitive",
        json!({ "size": fg_vector3("Size along each axis") }),
        &["pose", "size", "color"],
    );
    let cylinder = fg_primitive(
        "foxglove.CylinderPrimitive",
        json!({
            "size": fg_vector3("Size of the bounding box (x, y diameters; z height)"),
            "bottom_scale": { "type": "number" },
            "top_scale": { "type": "number" }
        }),
        &["pose", "size", "bottom_scale", "top_scale", "color"],
    );
    let line = fg_primitive(
        "foxglove.LinePrimitive",
        json!({
            "type": {
                "title": "foxglove.LineType",
                "oneOf": [
                    { "title": "LINE_STRIP", "const": 0 },
                    { "title": "LINE_LOOP", "const": 1 },
                    { "title": "LINE_LIST", "const": 2 }
                ]
            },
            "thickness": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "points": array_of(point3, "Points along the line"),
            "colors": array_of(fg_color(), "Per-point colours (empty: use color)"),
            "indices": array_of(json!({ "type": "integer", "minimum": 0 }), "Indices into points (empty: none)")
        }),
        &[
            "type",
            "pose",
            "thickness",
            "scale_invariant",
            "points",
            "color",
            "colors",
            "indices",
        ],
    );
    let text = fg_primitive(
        "foxglove.TextPrimitive",
        json!({
            "billboard": { "type": "boolean" },
            "font_size": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "text": { "type": "string" }
        }),
        &[
            "pose",
            "billboard",
            "font_size",
            "scale_invariant",
            "color",
            "text",
        ],
    );
    let unused =
        |d: &str| json!({ "type": "array", "items": { "type": "object" }, "description": d });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "foxglove.SceneUpdate",
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": array_of(json!({
                "title": "foxglove.SceneEntityDeletion",
                "type": "object",
                "properties": {
                    "timestamp": fg_time("Only matching entities earlier than this are deleted"),
                    "type": { "oneOf": [ { "title": "MATCHING_ID", "const": 0 }, { "title": "ALL", "const": 1 } ] },
                    "id": { "type": "string" }
                },
                "required": ["timestamp", "type", "id"]
            }), "Scene entities to delete"),
            "entities": array_of(json!({
                "title": "foxglove.SceneEntity",
                "type": "object",
                "properties": {
                    "timestamp": fg_time("Timestamp of the entity"),
                    "frame_id": { "type": "string" },
                    "id": { "type": "string" },
                    "lifetime": {
                        "type": "object",
                        "title": "duration",
                        "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } }
                    },
                    "frame_locked": { "type": "boolean" },
                    "metadata": array_of(json!({
                        "title": "foxglove.KeyValuePair",
                        "type": "object",
                        "properties": { "key": { "type": "string" }, "value": { "type": "string" } },
                        "required": ["key", "value"]
                    }), "Key/value metadata"),
                    "arrows": unused("Arrow primitives (unused)"),
                    "cubes": array_of(cube, "Cube primitives"),
                    "spheres": array_of(sphere, "Sphere primitives"),
                    "cylinders": array_of(cylinder, "Cylinder primitives"),
                    "lines": array_of(line, "Line primitives"),
                    "triangles": unused("Triangle list primitives (unused)"),
                    "texts": array_of(text, "Text primitives"),
                    "models": unused("Model primitives (unused)")
                },
                "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
                             "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"]
            }), "Scene entities to add or replace")
        },
        "required": ["deletions", "entities"]
    })
}
