//! The `/scene` topic: a `foxglove.SceneUpdate` per tick, so Foxglove's 3-D panel shows the
//! flight with no configuration.
//!
//! Every message is self-contained (the static map plus every drone), because Foxglove shows
//! only the latest message of a topic after a seek. The static part (arena, obstacles, goal) is
//! serialised once and spliced into each message.
use serde::Serialize;
use swarm_world::protocol::report::{
    CommandRecord, TickRecord, DRONE_ARRIVED, DRONE_CRASHED, DRONE_FLYING, DRONE_LOST,
    DRONE_REMOVED,
};
use swarm_world::scenario::{Obstacle, Scenario};

/// The frame every entity is expressed in (z up, metres).
pub const FRAME_ID: &str = "world";

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u64,
    nsec: u32,
}

impl Time {
    fn from_ns(ns: u64) -> Self {
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct V3 {
    x: f64,
    y: f64,
    z: f64,
}

impl From<[f64; 3]> for V3 {
    fn from(p: [f64; 3]) -> Self {
        V3 {
            x: p[0],
            y: p[1],
            z: p[2],
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

const IDENTITY: Quat = Quat {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

#[derive(Serialize, Clone, Copy)]
struct Pose {
    position: V3,
    orientation: Quat,
}

fn pose(p: [f64; 3]) -> Pose {
    Pose {
        position: p.into(),
        orientation: IDENTITY,
    }
}

/// An RGBA colour, components in 0..1.
#[derive(Serialize, Clone, Copy, Debug, PartialEq)]
pub struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// Colour of a drone by `DRONE_*` status: flying blue, arrived green, lost orange, removed
/// grey, crashed red.
pub fn status_color(status: u8) -> Color {
    match status {
        DRONE_FLYING => rgba(0.16, 0.42, 0.90, 1.0),
        DRONE_ARRIVED => rgba(0.18, 0.66, 0.30, 0.6),
        DRONE_LOST => rgba(0.95, 0.50, 0.05, 1.0),
        DRONE_REMOVED => rgba(0.50, 0.50, 0.50, 0.25),
        DRONE_CRASHED => rgba(0.85, 0.10, 0.10, 1.0),
        _ => rgba(0.8, 0.1, 0.8, 1.0),
    }
}

const OBSTACLE: Color = rgba(0.55, 0.56, 0.60, 0.85);
const GOAL: Color = rgba(0.18, 0.70, 0.30, 0.22);
const ARENA: Color = rgba(0.45, 0.45, 0.45, 0.9);
const PLAN: Color = rgba(0.95, 0.75, 0.10, 0.9);
const BEND: Color = rgba(0.95, 0.60, 0.05, 1.0);
const LABEL: Color = rgba(1.0, 1.0, 1.0, 1.0);

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: V3,
    color: Color,
}

#[derive(Serialize)]
struct Cube {
    pose: Pose,
    size: V3,
    color: Color,
}

#[derive(Serialize)]
struct Cylinder {
    pose: Pose,
    size: V3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

#[derive(Serialize)]
struct Line {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<V3>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

const LINE_STRIP: u8 = 0;
const LINE_LIST: u8 = 2;

#[derive(Serialize)]
struct Text {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Color,
    text: String,
}

#[derive(Serialize)]
struct KeyValue {
    key: &'static str,
    value: String,
}

#[derive(Serialize)]
struct Entity {
    timestamp: Time,
    frame_id: &'static str,
    id: String,
    lifetime: Time,
    frame_locked: bool,
    metadata: Vec<KeyValue>,
    arrows: [u8; 0],
    cubes: Vec<Cube>,
    spheres: Vec<Sphere>,
    cylinders: Vec<Cylinder>,
    lines: Vec<Line>,
    triangles: [u8; 0],
    texts: Vec<Text>,
    models: [u8; 0],
}

impl Entity {
    fn new(id: String, t: Time) -> Self {
        Entity {
            timestamp: t,
            frame_id: FRAME_ID,
            id,
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: Vec::new(),
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: Vec::new(),
            models: [],
        }
    }
}

/// Builds the `/scene` messages of one run.
pub struct SceneBuilder {
    /// The static entities (arena, obstacles, goal) as JSON objects separated by commas.
    static_json: Vec<u8>,
    goal_m: [f64; 3],
    drone_diameter_m: f64,
    /// The last command each drone sent: its bends are the planned path drawn.
    bends: Vec<Option<CommandRecord>>,
}

impl SceneBuilder {
    /// The static part of the scene, from the scenario.
    pub fn new(scenario: &Scenario) -> Self {
        let t0 = Time { sec: 0, nsec: 0 };
        let mut entities = Vec::new();

        let (lo, hi) = (scenario.arena.min_m, scenario.arena.max_m);
        let mut arena = Entity::new("arena".into(), t0);
        let corner = |i: usize| -> V3 {
            [
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ]
            .into()
        };
        let mut points = Vec::with_capacity(24);
        for a in 0..8usize {
            for bit in [1usize, 2, 4] {
                if a & bit == 0 {
                    points.push(corner(a));
                    points.push(corner(a | bit));
                }
            }
        }
        arena.lines.push(Line {
            kind: LINE_LIST,
            pose: pose([0.0; 3]),
            thickness: 1.5,
            scale_invariant: true,
            points,
            color: ARENA,
            colors: [],
            indices: [],
        });
        entities.push(arena);

        let mut obstacles = Entity::new("obstacles".into(), t0);
        for o in &scenario.obstacles {
            match o {
                Obstacle::Sphere { centre_m, radius_m } => obstacles.spheres.push(Sphere {
                    pose: pose(*centre_m),
                    size: [2.0 * radius_m; 3].into(),
                    color: OBSTACLE,
                }),
                Obstacle::Box {
                    centre_m,
                    half_extents_m,
                } => obstacles.cubes.push(Cube {
                    pose: pose(*centre_m),
                    size: [
                        2.0 * half_extents_m[0],
                        2.0 * half_extents_m[1],
                        2.0 * half_extents_m[2],
                    ]
                    .into(),
                    color: OBSTACLE,
                }),
                Obstacle::Cylinder {
                    base_m,
                    radius_m,
                    height_m,
                } => obstacles.cylinders.push(Cylinder {
                    pose: pose([base_m[0], base_m[1], base_m[2] + height_m / 2.0]),
                    size: [2.0 * radius_m, 2.0 * radius_m, *height_m].into(),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: OBSTACLE,
                }),
            }
        }
        entities.push(obstacles);

        let g = &scenario.goal;
        let mut goal = Entity::new("goal".into(), t0);
        goal.spheres.push(Sphere {
            pose: pose(g.centre_m),
            size: [2.0 * g.radius_m; 3].into(),
            color: GOAL,
        });
        goal.texts.push(Text {
            pose: pose([g.centre_m[0], g.centre_m[1], g.centre_m[2] + g.radius_m]),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: rgba(0.1, 0.5, 0.2, 1.0),
            text: "goal".into(),
        });
        entities.push(goal);

        let mut static_json = Vec::new();
        for (k, e) in entities.iter().enumerate() {
            if k > 0 {
                static_json.push(b',');
            }
            // Serialising plain structs of numbers and strings cannot fail.
            serde_json::to_writer(&mut static_json, e).expect("scene entity serialises");
        }
        SceneBuilder {
            static_json,
            goal_m: g.centre_m,
            drone_diameter_m: scenario.r_min_m,
            bends: vec![None; scenario.drones()],
        }
    }

    /// Writes the `SceneUpdate` JSON of one tick into `out` (cleared first).
    pub fn write_tick(&mut self, record: &TickRecord, log_time_ns: u64, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(b"{\"deletions\":[],\"entities\":[");
        out.extend_from_slice(&self.static_json);
        let t = Time::from_ns(log_time_ns);
        if self.bends.len() < record.drones.len() {
            self.bends.resize(record.drones.len(), None);
        }
        let d = self.drone_diameter_m;
        for (i, drone) in record.drones.iter().enumerate() {
            if let Some(c) = &drone.command {
                self.bends[i] = Some(*c);
            }
            let p = drone.position_m;
            let mut e = Entity::new(format!("drone/{i}"), t);
            e.metadata.push(KeyValue {
                key: "status",
                value: swarm_world::protocol::status_name(drone.status).into(),
            });
            e.spheres.push(Sphere {
                pose: pose(p),
                size: [d; 3].into(),
                color: status_color(drone.status),
            });
            if drone.status == DRONE_FLYING || drone.status == DRONE_LOST {
                if let Some(c) = &self.bends[i] {
                    // Every bend of the path (k-bend paths have up to four), then the goal.
                    let mut points = vec![p.into()];
                    for s in c.bends() {
                        e.spheres.push(Sphere {
                            pose: pose(s),
                            size: [0.3 * d; 3].into(),
                            color: BEND,
                        });
                        points.push(s.into());
                    }
                    points.push(self.goal_m.into());
                    e.lines.push(Line {
                        kind: LINE_STRIP,
                        pose: pose([0.0; 3]),
                        thickness: 1.5,
                        scale_invariant: true,
                        points,
                        color: PLAN,
                        colors: [],
                        indices: [],
                    });
                }
            }
            if drone.status != DRONE_REMOVED {
                e.texts.push(Text {
                    pose: pose([p[0], p[1], p[2] + 0.75 * d]),
                    billboard: true,
                    font_size: 12.0,
                    scale_invariant: true,
                    color: LABEL,
                    text: i.to_string(),
                });
            }
            out.push(b',');
            serde_json::to_writer(&mut *out, &e).expect("scene entity serialises");
        }
        out.extend_from_slice(b"]}");
    }
}

#[derive(Serialize)]
struct FrameTransform {
    timestamp: Time,
    parent_frame_id: &'static str,
    child_frame_id: String,
    translation: V3,
    rotation: Quat,
}

/// The frame of drone `i` (`drone/<i>`), child of [`FRAME_ID`].
pub fn drone_frame(i: usize) -> String {
    format!("drone/{i}")
}

/// Writes the `foxglove.FrameTransforms` JSON of one tick into `out` (cleared first): every
/// drone's frame at its position (no attitude is simulated: identity rotation).
pub fn write_transforms(record: &TickRecord, log_time_ns: u64, out: &mut Vec<u8>) {
    out.clear();
    let t = Time::from_ns(log_time_ns);
    let transforms: Vec<FrameTransform> = record
        .drones
        .iter()
        .enumerate()
        .map(|(i, d)| FrameTransform {
            timestamp: t,
            parent_frame_id: FRAME_ID,
            child_frame_id: drone_frame(i),
            translation: d.position_m.into(),
            rotation: IDENTITY,
        })
        .collect();
    // Plain structs of numbers and strings always serialise.
    serde_json::to_writer(out, &serde_json::json!({ "transforms": transforms }))
        .expect("frame transforms serialise");
}
