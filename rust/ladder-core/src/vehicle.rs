//! Vehicle files (MODEL.md sec. 1): parse and validate a TOML into [`Vehicle`], errors name file and key.
//!
//! Angles whose key ends in `_deg` are degrees in the file and radians here (the field drops the
//! suffix). Array indices in key paths are 0-based (`outrigger[2]` is FR). Integers are accepted
//! where a number is expected. Refused besides wrong types and ranges: unknown keys (with the
//! nearest known key suggested) and physically impossible vehicles (an inertia that is not
//! positive definite, a leg shorter than 1 mm or ending on a wheel point, a centre of mass
//! outside its body, an angle outside +-90 deg).

use std::path::Path;

use ladder_eom::{BodyData, OutriggerData, VehicleData, WheelData};
use serde::Serialize;
use toml::{Table, Value};

use crate::error::{LadderError, Result};

/// Order of the outriggers and wheels in q, y and the file.
pub const CORNER_NAMES: [&str; 4] = ["RR", "RL", "FR", "FL"];

/// A vehicle file, everything it holds (SI units, radians).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vehicle {
    /// The file it was read from (as given), used in error messages.
    pub source: String,
    pub name: String,
    pub description: String,
    pub chassis: Chassis,
    /// RR, RL, FR, FL.
    pub outriggers: [Outrigger; 4],
    /// RR, RL, FR, FL.
    pub wheels: [Wheel; 4],
    pub stiffness: Stiffness,
    pub damping: Damping,
    pub ladder: Ladder,
    pub sensors: Sensors,
}

/// `[chassis]`: body lengths l1..l4 (m), B4's height offset h (m), the bodies B1..B4.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Chassis {
    pub lengths: [f64; 4],
    pub h: f64,
    pub bodies: [Body; 4],
}

/// `[[chassis.body]]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Body {
    pub name: String,
    /// kg.
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// About the centre of mass, inertial axes at q = 0, row-major (kg m^2).
    pub inertia: [[f64; 3]; 3],
}

/// Side of an outrigger.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Side {
    Right,
    Left,
}

impl Side {
    /// sigma of MODEL.md sec. 3: -1 right, +1 left.
    pub fn sigma(self) -> f64 {
        match self {
            Side::Right => -1.0,
            Side::Left => 1.0,
        }
    }
}

/// Axle of a wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Axle {
    Rear,
    Front,
}

/// `[[outrigger]]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outrigger {
    pub name: String,
    /// Chassis body it is mounted to, 1..=4.
    pub body: usize,
    pub side: Side,
    /// Joint position in the body frame (m).
    pub pivot: [f64; 3],
    /// Pivot to ground contact (m).
    pub length: f64,
    /// Tilt without load (rad; `beta0_deg` in the file).
    pub beta0: f64,
    /// kg.
    pub mass: f64,
    /// Pivot to the leg's centre of mass along the leg (m).
    pub com_along: f64,
}

/// `[[wheel]]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Wheel {
    pub name: String,
    /// Chassis body it belongs to, 1..=4.
    pub body: usize,
    pub axle: Axle,
    /// Tyre contact point in the body frame (m).
    pub point: [f64; 3],
    /// Tyre force at q = 0 (N).
    pub preload: f64,
}

/// `[stiffness]`: the nominal p.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stiffness {
    /// N m/rad.
    pub k_l: f64,
    /// N/m.
    pub k_g: f64,
    /// kT1..kT3 (N m/rad).
    pub k_t: [f64; 3],
    /// kB1..kB3 (N m/rad).
    pub k_b: [f64; 3],
    /// N/m.
    pub k_wr: f64,
    /// N/m.
    pub k_wf: f64,
}

impl Stiffness {
    /// p = [kL, kG, kT1, kT2, kT3, kB1, kB2, kB3, kWR, kWF] (MODEL.md sec. 2).
    pub fn p(&self) -> [f64; 10] {
        let (t, b) = (self.k_t, self.k_b);
        [
            self.k_l, self.k_g, t[0], t[1], t[2], b[0], b[1], b[2], self.k_wr, self.k_wf,
        ]
    }
}

/// `[damping]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Damping {
    /// N m s/rad.
    pub d_l: f64,
    /// N s/m.
    pub d_g: f64,
    /// N s/m.
    pub d_wr: f64,
    /// N s/m.
    pub d_wf: f64,
}

/// `[ladder]`: load model and ladder mode (MODEL.md sec. 6-7).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ladder {
    /// Ladder set without cage (kg).
    pub mass: f64,
    /// m.
    pub com_at_min: f64,
    /// d(com distance)/d(length).
    pub com_per_length: f64,
    /// kg.
    pub cage_mass: f64,
    /// m (may be negative).
    pub pivot_offset: f64,
    /// m.
    pub length_min: f64,
    /// m.
    pub length_max: f64,
    /// rad (`elevation_min_deg`).
    pub elevation_min: f64,
    /// rad (`elevation_max_deg`).
    pub elevation_max: f64,
    /// Hz.
    pub mode_freq_ref: f64,
    /// m.
    pub mode_length_ref: f64,
    pub mode_freq_exponent: f64,
    pub mode_damping_ratio: f64,
    /// kg.
    pub mode_mass: f64,
    /// rad/s (`elevation_rate_max_deg`).
    pub elevation_rate_max: f64,
    /// s.
    pub elevation_time_constant: f64,
    /// Slew drive (optional keys, docs/LADDER_MODES.md): maximum slew rate, rad/s
    /// (`slew_rate_max_deg`, default 6 deg/s: one turn a minute).
    pub slew_rate_max: f64,
    /// s: time of the drive's ramp from rest to `slew_rate_max` (default 2 s).
    pub slew_ramp_time: f64,
    /// s: ramp time of an emergency stop from `slew_rate_max` (default 0.5 s).
    pub slew_emergency_ramp_time: f64,
    /// First horizontal bending mode (optional keys; defaults: the vertical mode's values):
    /// Hz at `mode_length_ref`.
    pub horizontal_mode_freq_ref: f64,
    pub horizontal_mode_freq_exponent: f64,
    pub horizontal_mode_damping_ratio: f64,
    /// kg.
    pub horizontal_mode_mass: f64,
}

/// Defaults of the optional slew keys of `[ladder]` (docs/LADDER_MODES.md).
pub const SLEW_RATE_MAX_DEG_DEFAULT: f64 = 6.0;
pub const SLEW_RAMP_TIME_DEFAULT: f64 = 2.0;
pub const SLEW_EMERGENCY_RAMP_TIME_DEFAULT: f64 = 0.5;

/// `[sensors]` (MODEL.md sec. 8).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sensors {
    /// kg.
    pub scale_resolution_kg: f64,
    /// s.
    pub scale_period: f64,
    /// N.
    pub scale_noise: f64,
    /// N.
    pub plate_weight: f64,
    /// rad.
    pub incl_resolution: f64,
    /// s.
    pub incl_period: f64,
    /// rad.
    pub incl_noise: f64,
    /// um/m per m of tip deflection.
    pub strain_per_deflection: f64,
}

impl Vehicle {
    /// Read and validate a vehicle file; errors name `path` as given.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| LadderError::File {
            file: file.clone(),
            msg: format!("cannot read vehicle file: {e}"),
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate vehicle TOML text; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        let table: Table = text
            .parse()
            .map_err(|e: toml::de::Error| LadderError::File {
                file: source_name.to_string(),
                msg: format!("not a valid TOML file: {}", e.to_string().trim_end()),
            })?;
        let cx = Cx { file: source_name };
        let root = Node {
            table: &table,
            path: String::new(),
        };
        parse_vehicle(&cx, &root)
    }

    /// The nominal stiffness p (10, MODEL.md order).
    pub fn nominal_p(&self) -> [f64; 10] {
        self.stiffness.p()
    }

    /// What the generated equations need (geometry, masses, damping).
    pub fn vehicle_data(&self) -> VehicleData {
        let bodies = self.chassis.bodies.clone().map(|b| BodyData {
            mass: b.mass,
            com: b.com,
            inertia: b.inertia,
        });
        let outriggers = self.outriggers.clone().map(|o| OutriggerData {
            body: o.body,
            sigma: o.side.sigma(),
            pivot: o.pivot,
            length: o.length,
            beta0: o.beta0,
            mass: o.mass,
            com_along: o.com_along,
        });
        let wheels = self.wheels.clone().map(|w| WheelData {
            body: w.body,
            rear: w.axle == Axle::Rear,
            point: w.point,
            preload: w.preload,
        });
        VehicleData {
            lengths: self.chassis.lengths,
            h: self.chassis.h,
            bodies,
            outriggers,
            wheels,
            d_l: self.damping.d_l,
            d_g: self.damping.d_g,
            d_wr: self.damping.d_wr,
            d_wf: self.damping.d_wf,
        }
    }

    /// The vehicle-constant vector g of the generated functions.
    pub fn geometry_vector(&self) -> [f64; ladder_eom::NG] {
        ladder_eom::geometry_vector(&self.vehicle_data())
    }
}

// ---------------------------------------------------------------------------------------------
// validation helpers: a table with its key path

struct Cx<'a> {
    file: &'a str,
}

impl Cx<'_> {
    fn err(&self, key: &str, msg: impl Into<String>) -> LadderError {
        LadderError::Vehicle {
            file: self.file.to_string(),
            key: key.to_string(),
            msg: msg.into(),
        }
    }
}

struct Node<'a> {
    table: &'a Table,
    path: String,
}

/// Which values a number may take.
#[derive(Clone, Copy)]
enum Range {
    Any,
    Positive,
    NonNegative,
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

impl<'a> Node<'a> {
    fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_string()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    fn get(&self, cx: &Cx, k: &str) -> Result<&'a Value> {
        self.table
            .get(k)
            .ok_or_else(|| cx.err(&self.key(k), "is missing"))
    }

    fn table(&self, cx: &Cx, k: &str) -> Result<Node<'a>> {
        match self.get(cx, k)? {
            Value::Table(t) => Ok(Node {
                table: t,
                path: self.key(k),
            }),
            v => Err(cx.err(
                &self.key(k),
                format!("must be a table, got {}", type_name(v)),
            )),
        }
    }

    /// An array of exactly `n` tables (`[[k]]`).
    fn tables(&self, cx: &Cx, k: &str, n: usize) -> Result<Vec<Node<'a>>> {
        let key = self.key(k);
        let arr = match self.get(cx, k)? {
            Value::Array(a) => a,
            v => {
                return Err(cx.err(
                    &key,
                    format!("must be an array of tables, got {}", type_name(v)),
                ))
            }
        };
        if arr.len() != n {
            return Err(cx.err(&key, format!("must have {n} entries, got {}", arr.len())));
        }
        arr.iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Table(t) => Ok(Node {
                    table: t,
                    path: format!("{key}[{i}]"),
                }),
                v => Err(cx.err(
                    &format!("{key}[{i}]"),
                    format!("must be a table, got {}", type_name(v)),
                )),
            })
            .collect()
    }

    fn string(&self, cx: &Cx, k: &str) -> Result<String> {
        match self.get(cx, k)? {
            Value::String(s) => Ok(s.clone()),
            v => Err(cx.err(
                &self.key(k),
                format!("must be a string, got {}", type_name(v)),
            )),
        }
    }

    fn number(&self, cx: &Cx, k: &str, range: Range) -> Result<f64> {
        let v = self.get(cx, k)?;
        check_number(cx, &self.key(k), v, range)
    }

    /// An optional number: `default` when the key is absent, else checked as `number`.
    fn number_or(&self, cx: &Cx, k: &str, range: Range, default: f64) -> Result<f64> {
        match self.table.get(k) {
            None => Ok(default),
            Some(v) => check_number(cx, &self.key(k), v, range),
        }
    }

    /// A number in degrees in the file (key `k` ends in `_deg`), returned in radians.
    fn degrees(&self, cx: &Cx, k: &str) -> Result<f64> {
        Ok(self.number(cx, k, Range::Any)?.to_radians())
    }

    /// An angle in degrees within +-90 deg (a tilt or an elevation), returned in radians.
    fn angle(&self, cx: &Cx, k: &str) -> Result<f64> {
        let deg = self.number(cx, k, Range::Any)?;
        if deg.abs() > 90.0 {
            return Err(cx.err(
                &self.key(k),
                format!("must be within -90 .. 90 deg, got {deg}"),
            ));
        }
        Ok(deg.to_radians())
    }

    fn integer(&self, cx: &Cx, k: &str) -> Result<i64> {
        match self.get(cx, k)? {
            Value::Integer(i) => Ok(*i),
            v => Err(cx.err(
                &self.key(k),
                format!("must be an integer, got {}", type_name(v)),
            )),
        }
    }

    fn numbers<const N: usize>(&self, cx: &Cx, k: &str, range: Range) -> Result<[f64; N]> {
        let key = self.key(k);
        numbers_of(cx, &key, self.get(cx, k)?, range)
    }

    /// Body index 1..=4.
    fn body_index(&self, cx: &Cx, k: &str) -> Result<usize> {
        let b = self.integer(cx, k)?;
        if (1..=4).contains(&b) {
            Ok(b as usize)
        } else {
            Err(cx.err(&self.key(k), format!("must be a body index 1..=4, got {b}")))
        }
    }

    /// A string that must be one of `choices`.
    fn choice(&self, cx: &Cx, k: &str, choices: &[&str]) -> Result<usize> {
        let s = self.string(cx, k)?;
        choices.iter().position(|c| *c == s).ok_or_else(|| {
            let list = choices
                .iter()
                .map(|c| format!("\"{c}\""))
                .collect::<Vec<_>>()
                .join(" or ");
            cx.err(&self.key(k), format!("must be {list}, got \"{s}\""))
        })
    }

    /// The `name` of the i-th corner (RR RL FR FL) must match the order of q.
    fn corner_name(&self, cx: &Cx, i: usize) -> Result<String> {
        let name = self.string(cx, "name")?;
        if name != CORNER_NAMES[i] {
            return Err(cx.err(
                &self.key("name"),
                format!(
                    "must be \"{}\" (order RR, RL, FR, FL), got \"{name}\"",
                    CORNER_NAMES[i]
                ),
            ));
        }
        Ok(name)
    }
}

/// Shortest leg (pivot to foot) a vehicle may have (m): a shorter one is a typo, and its foot
/// would sit on its pivot.
pub const MIN_LEG_LENGTH: f64 = 1e-3;

/// Closest a foot may come to a wheel's contact point at q = 0 (m): two contacts on one point
/// make the stiffness matrix singular.
pub const MIN_CONTACT_DISTANCE: f64 = 1e-3;

/// Box (m, +-) around a chassis body's frame origin that its centre of mass must lie in across
/// (y) and up (z): MODEL.md gives the bodies a length l_i along x only, so y and z get a bound
/// no road vehicle comes near.
pub const COM_BOX_YZ: f64 = 5.0;

/// Refuse keys of `n` that are not in `known`, suggesting the nearest known key.
fn known_keys(cx: &Cx, n: &Node, known: &[&str]) -> Result<()> {
    for k in n.table.keys() {
        if known.contains(&k.as_str()) {
            continue;
        }
        let section = if n.path.is_empty() {
            "at the top level".to_string()
        } else {
            format!("in [{}]", n.path)
        };
        let best = known
            .iter()
            .map(|c| (edit_distance(&k.to_lowercase(), &c.to_lowercase()), *c))
            .min();
        let hint = match best {
            Some((d, c)) if d <= 2.max(k.len() / 3) => format!("did you mean `{c}`?"),
            _ => format!("known keys: {}", known.join(", ")),
        };
        return Err(cx.err(&n.key(k), format!("is an unknown key {section}; {hint}")));
    }
    Ok(())
}

/// Levenshtein distance of two strings (by characters).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

fn check_number(cx: &Cx, key: &str, v: &Value, range: Range) -> Result<f64> {
    let x = match v {
        Value::Float(x) => *x,
        Value::Integer(i) => *i as f64,
        v => return Err(cx.err(key, format!("must be a number, got {}", type_name(v)))),
    };
    if !x.is_finite() {
        return Err(cx.err(key, format!("must be finite, got {x}")));
    }
    match range {
        Range::Positive if x <= 0.0 => Err(cx.err(key, format!("must be > 0, got {x}"))),
        Range::NonNegative if x < 0.0 => Err(cx.err(key, format!("must be >= 0, got {x}"))),
        _ => Ok(x),
    }
}

fn numbers_of<const N: usize>(cx: &Cx, key: &str, v: &Value, range: Range) -> Result<[f64; N]> {
    let arr = match v {
        Value::Array(a) => a,
        v => {
            return Err(cx.err(
                key,
                format!("must be an array of {N} numbers, got {}", type_name(v)),
            ))
        }
    };
    if arr.len() != N {
        return Err(cx.err(key, format!("must have {N} entries, got {}", arr.len())));
    }
    let mut out = [0.0; N];
    for (i, x) in arr.iter().enumerate() {
        out[i] = check_number(cx, &format!("{key}[{i}]"), x, range)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// the sections

fn parse_vehicle(cx: &Cx, root: &Node) -> Result<Vehicle> {
    let name = root.string(cx, "name")?;
    let description = root.string(cx, "description")?;
    let chassis = parse_chassis(cx, &root.table(cx, "chassis")?)?;
    let outriggers = root
        .tables(cx, "outrigger", 4)?
        .iter()
        .enumerate()
        .map(|(i, n)| parse_outrigger(cx, n, i))
        .collect::<Result<Vec<_>>>()?;
    let wheels = root
        .tables(cx, "wheel", 4)?
        .iter()
        .enumerate()
        .map(|(i, n)| parse_wheel(cx, n, i))
        .collect::<Result<Vec<_>>>()?;
    let stiffness = parse_stiffness(cx, &root.table(cx, "stiffness")?)?;
    let damping = parse_damping(cx, &root.table(cx, "damping")?)?;
    let ladder = parse_ladder(cx, &root.table(cx, "ladder")?)?;
    let sensors = parse_sensors(cx, &root.table(cx, "sensors")?)?;
    known_keys(
        cx,
        root,
        &[
            "name",
            "description",
            "chassis",
            "outrigger",
            "wheel",
            "stiffness",
            "damping",
            "ladder",
            "sensors",
        ],
    )?;
    let v = Vehicle {
        source: cx.file.to_string(),
        name,
        description,
        chassis,
        outriggers: four(outriggers),
        wheels: four(wheels),
        stiffness,
        damping,
        ladder,
        sensors,
    };
    check_geometry(cx, &v)?;
    Ok(v)
}

/// What the sections cannot check alone: centres of mass inside their bodies and feet off the
/// wheels' contact points (MODEL.md sec. 3: body frames at the origins of eq. 7).
fn check_geometry(cx: &Cx, v: &Vehicle) -> Result<()> {
    for (i, b) in v.chassis.bodies.iter().enumerate() {
        let half = 0.5 * v.chassis.lengths[i];
        let key = format!("chassis.body[{i}].com");
        if b.com[0].abs() > half {
            return Err(cx.err(
                &key,
                format!(
                    "must lie within body {} (|x| <= l{} / 2 = {half} m), got x = {} m",
                    b.name,
                    i + 1,
                    b.com[0]
                ),
            ));
        }
        if let Some(k) = (1..3).find(|&k| b.com[k].abs() > COM_BOX_YZ) {
            return Err(cx.err(
                &key,
                format!(
                    "must lie within +-{COM_BOX_YZ} m of body {}'s origin across and up, got {} = {} m",
                    b.name,
                    ["x", "y", "z"][k],
                    b.com[k]
                ),
            ));
        }
    }
    let points = crate::model::contact_points(&v.vehicle_data());
    for m in 0..4 {
        for j in 0..4 {
            let (f, w) = (points[m], points[4 + j]);
            let d = ((f[0] - w[0]).powi(2) + (f[1] - w[1]).powi(2) + (f[2] - w[2]).powi(2)).sqrt();
            if d < MIN_CONTACT_DISTANCE {
                return Err(cx.err(
                    &format!("outrigger[{m}]"),
                    format!(
                        "ends on the contact point of wheel {} (foot {d:e} m from it, at least \
                         {MIN_CONTACT_DISTANCE} m needed)",
                        CORNER_NAMES[j]
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn four<T>(v: Vec<T>) -> [T; 4] {
    v.try_into()
        .unwrap_or_else(|_| unreachable!("tables() checked the count"))
}

fn parse_chassis(cx: &Cx, n: &Node) -> Result<Chassis> {
    let lengths = n.numbers::<4>(cx, "lengths", Range::Positive)?;
    let h = n.number(cx, "h", Range::Any)?;
    let bodies = n
        .tables(cx, "body", 4)?
        .iter()
        .map(|b| parse_body(cx, b))
        .collect::<Result<Vec<_>>>()?;
    known_keys(cx, n, &["lengths", "h", "body"])?;
    Ok(Chassis {
        lengths,
        h,
        bodies: four(bodies),
    })
}

fn parse_body(cx: &Cx, n: &Node) -> Result<Body> {
    let name = n.string(cx, "name")?;
    let mass = n.number(cx, "mass", Range::Positive)?;
    let com = n.numbers::<3>(cx, "com", Range::Any)?;
    let key = n.key("inertia");
    let rows = match n.get(cx, "inertia")? {
        Value::Array(a) if a.len() == 3 => a,
        Value::Array(a) => {
            return Err(cx.err(&key, format!("must be a 3 x 3 array, got {} rows", a.len())))
        }
        v => return Err(cx.err(&key, format!("must be a 3 x 3 array, got {}", type_name(v)))),
    };
    let mut inertia = [[0.0; 3]; 3];
    for (r, row) in rows.iter().enumerate() {
        inertia[r] = numbers_of::<3>(cx, &format!("{key}[{r}]"), row, Range::Any)?;
    }
    for (r, row) in inertia.iter().enumerate() {
        if row[r] <= 0.0 {
            return Err(cx.err(
                &format!("{key}[{r}][{r}]"),
                format!("must be > 0 (a moment of inertia), got {}", row[r]),
            ));
        }
    }
    for r in 0..3 {
        for c in 0..r {
            let (a, b) = (inertia[r][c], inertia[c][r]);
            if (a - b).abs() > 1e-9 * (inertia[r][r] + inertia[c][c]) {
                return Err(cx.err(
                    &key,
                    format!("must be symmetric, got [{r}][{c}] = {a} and [{c}][{r}] = {b}"),
                ));
            }
        }
    }
    // A real body's inertia is positive definite: all three principal moments > 0.
    let eig = nalgebra::Matrix3::from_fn(|r, c| inertia[r][c]).symmetric_eigenvalues();
    let trace = inertia[0][0] + inertia[1][1] + inertia[2][2];
    if eig.iter().any(|&l| l.is_nan() || l <= 1e-12 * trace) {
        return Err(cx.err(
            &key,
            format!(
                "must be positive definite (body {name}), got eigenvalues {:.6}, {:.6}, {:.6} kg m^2",
                eig[0], eig[1], eig[2]
            ),
        ));
    }
    known_keys(cx, n, &["name", "mass", "com", "inertia"])?;
    Ok(Body {
        name,
        mass,
        com,
        inertia,
    })
}

fn parse_outrigger(cx: &Cx, n: &Node, i: usize) -> Result<Outrigger> {
    let o = Outrigger {
        name: n.corner_name(cx, i)?,
        body: n.body_index(cx, "body")?,
        side: [Side::Right, Side::Left][n.choice(cx, "side", &["right", "left"])?],
        pivot: n.numbers::<3>(cx, "pivot", Range::Any)?,
        length: n.number(cx, "length", Range::Positive)?,
        beta0: n.angle(cx, "beta0_deg")?,
        mass: n.number(cx, "mass", Range::Positive)?,
        com_along: n.number(cx, "com_along", Range::Positive)?,
    };
    if o.length < MIN_LEG_LENGTH {
        return Err(cx.err(
            &n.key("length"),
            format!(
                "must be at least {MIN_LEG_LENGTH} m (a leg), got {} m",
                o.length
            ),
        ));
    }
    if o.com_along > o.length {
        return Err(cx.err(
            &n.key("com_along"),
            format!(
                "must lie on the leg (0 < com_along <= length = {} m), got {} m",
                o.length, o.com_along
            ),
        ));
    }
    known_keys(
        cx,
        n,
        &[
            "name",
            "body",
            "side",
            "pivot",
            "length",
            "beta0_deg",
            "mass",
            "com_along",
        ],
    )?;
    Ok(o)
}

fn parse_wheel(cx: &Cx, n: &Node, i: usize) -> Result<Wheel> {
    let w = Wheel {
        name: n.corner_name(cx, i)?,
        body: n.body_index(cx, "body")?,
        axle: [Axle::Rear, Axle::Front][n.choice(cx, "axle", &["rear", "front"])?],
        point: n.numbers::<3>(cx, "point", Range::Any)?,
        preload: n.number(cx, "preload", Range::NonNegative)?,
    };
    known_keys(cx, n, &["name", "body", "axle", "point", "preload"])?;
    Ok(w)
}

fn parse_stiffness(cx: &Cx, n: &Node) -> Result<Stiffness> {
    let k = Stiffness {
        k_l: n.number(cx, "kL", Range::Positive)?,
        k_g: n.number(cx, "kG", Range::Positive)?,
        k_t: n.numbers::<3>(cx, "kT", Range::Positive)?,
        k_b: n.numbers::<3>(cx, "kB", Range::Positive)?,
        k_wr: n.number(cx, "kWR", Range::Positive)?,
        k_wf: n.number(cx, "kWF", Range::Positive)?,
    };
    known_keys(cx, n, &["kL", "kG", "kT", "kB", "kWR", "kWF"])?;
    Ok(k)
}

fn parse_damping(cx: &Cx, n: &Node) -> Result<Damping> {
    let d = Damping {
        d_l: n.number(cx, "dL", Range::NonNegative)?,
        d_g: n.number(cx, "dG", Range::NonNegative)?,
        d_wr: n.number(cx, "dWR", Range::NonNegative)?,
        d_wf: n.number(cx, "dWF", Range::NonNegative)?,
    };
    known_keys(cx, n, &["dL", "dG", "dWR", "dWF"])?;
    Ok(d)
}

fn parse_ladder(cx: &Cx, n: &Node) -> Result<Ladder> {
    let l = Ladder {
        mass: n.number(cx, "mass", Range::Positive)?,
        com_at_min: n.number(cx, "com_at_min", Range::Positive)?,
        com_per_length: n.number(cx, "com_per_length", Range::Any)?,
        cage_mass: n.number(cx, "cage_mass", Range::Positive)?,
        pivot_offset: n.number(cx, "pivot_offset", Range::Any)?,
        length_min: n.number(cx, "length_min", Range::Positive)?,
        length_max: n.number(cx, "length_max", Range::Positive)?,
        elevation_min: n.angle(cx, "elevation_min_deg")?,
        elevation_max: n.angle(cx, "elevation_max_deg")?,
        mode_freq_ref: n.number(cx, "mode_freq_ref", Range::Positive)?,
        mode_length_ref: n.number(cx, "mode_length_ref", Range::Positive)?,
        mode_freq_exponent: n.number(cx, "mode_freq_exponent", Range::Any)?,
        mode_damping_ratio: n.number(cx, "mode_damping_ratio", Range::NonNegative)?,
        mode_mass: n.number(cx, "mode_mass", Range::Positive)?,
        elevation_rate_max: n.degrees(cx, "elevation_rate_max_deg")?,
        elevation_time_constant: n.number(cx, "elevation_time_constant", Range::Positive)?,
        slew_rate_max: n
            .number_or(
                cx,
                "slew_rate_max_deg",
                Range::Positive,
                SLEW_RATE_MAX_DEG_DEFAULT,
            )?
            .to_radians(),
        slew_ramp_time: n.number_or(
            cx,
            "slew_ramp_time",
            Range::Positive,
            SLEW_RAMP_TIME_DEFAULT,
        )?,
        slew_emergency_ramp_time: n.number_or(
            cx,
            "slew_emergency_ramp_time",
            Range::Positive,
            SLEW_EMERGENCY_RAMP_TIME_DEFAULT,
        )?,
        horizontal_mode_freq_ref: 0.0,
        horizontal_mode_freq_exponent: 0.0,
        horizontal_mode_damping_ratio: 0.0,
        horizontal_mode_mass: 0.0,
    };
    let l = Ladder {
        horizontal_mode_freq_ref: n.number_or(
            cx,
            "horizontal_mode_freq_ref",
            Range::Positive,
            l.mode_freq_ref,
        )?,
        horizontal_mode_freq_exponent: n.number_or(
            cx,
            "horizontal_mode_freq_exponent",
            Range::Any,
            l.mode_freq_exponent,
        )?,
        horizontal_mode_damping_ratio: n.number_or(
            cx,
            "horizontal_mode_damping_ratio",
            Range::NonNegative,
            l.mode_damping_ratio,
        )?,
        horizontal_mode_mass: n.number_or(
            cx,
            "horizontal_mode_mass",
            Range::Positive,
            l.mode_mass,
        )?,
        ..l
    };
    if l.length_max < l.length_min {
        return Err(cx.err(
            &n.key("length_max"),
            format!(
                "must be >= length_min = {}, got {}",
                l.length_min, l.length_max
            ),
        ));
    }
    if l.elevation_max < l.elevation_min {
        return Err(cx.err(&n.key("elevation_max_deg"), "must be >= elevation_min_deg"));
    }
    if l.elevation_rate_max <= 0.0 {
        return Err(cx.err(
            &n.key("elevation_rate_max_deg"),
            format!("must be > 0, got {}", l.elevation_rate_max.to_degrees()),
        ));
    }
    known_keys(
        cx,
        n,
        &[
            "mass",
            "com_at_min",
            "com_per_length",
            "cage_mass",
            "pivot_offset",
            "length_min",
            "length_max",
            "elevation_min_deg",
            "elevation_max_deg",
            "mode_freq_ref",
            "mode_length_ref",
            "mode_freq_exponent",
            "mode_damping_ratio",
            "mode_mass",
            "elevation_rate_max_deg",
            "elevation_time_constant",
            "slew_rate_max_deg",
            "slew_ramp_time",
            "slew_emergency_ramp_time",
            "horizontal_mode_freq_ref",
            "horizontal_mode_freq_exponent",
            "horizontal_mode_damping_ratio",
            "horizontal_mode_mass",
        ],
    )?;
    Ok(l)
}

fn parse_sensors(cx: &Cx, n: &Node) -> Result<Sensors> {
    known_keys(
        cx,
        n,
        &[
            "scale_resolution_kg",
            "scale_period",
            "scale_noise",
            "plate_weight",
            "incl_resolution",
            "incl_period",
            "incl_noise",
            "strain_per_deflection",
        ],
    )?;
    Ok(Sensors {
        scale_resolution_kg: n.number(cx, "scale_resolution_kg", Range::Positive)?,
        scale_period: n.number(cx, "scale_period", Range::Positive)?,
        scale_noise: n.number(cx, "scale_noise", Range::NonNegative)?,
        plate_weight: n.number(cx, "plate_weight", Range::NonNegative)?,
        incl_resolution: n.number(cx, "incl_resolution", Range::Positive)?,
        incl_period: n.number(cx, "incl_period", Range::Positive)?,
        incl_noise: n.number(cx, "incl_noise", Range::NonNegative)?,
        strain_per_deflection: n.number(cx, "strain_per_deflection", Range::Any)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference vehicle of the repository's test data (`tests/data`, a copy of the shared
    /// folder), so that the tests need nothing beside the clone.
    fn alpha_text() -> String {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data/vehicles/alpha.toml");
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    /// Replace the first `from` after the `k`-th occurrence of `header` (k = 0 the first).
    fn edit(text: &str, header: &str, k: usize, from: &str, to: &str) -> String {
        let mut at = 0;
        for _ in 0..=k {
            at += text[at..].find(header).expect("header") + header.len();
        }
        let pos = at + text[at..].find(from).expect("from");
        format!("{}{to}{}", &text[..pos], &text[pos + from.len()..])
    }

    /// Drop the `k`-th `[[header]]` table (up to the next table header).
    fn drop_table(text: &str, header: &str, k: usize) -> String {
        let starts: Vec<usize> = text.match_indices(header).map(|(i, _)| i).collect();
        let s = starts[k];
        let e = text[s + 1..].find("\n[").map_or(text.len(), |i| s + 2 + i);
        format!("{}{}", &text[..s], &text[e..])
    }

    #[test]
    fn alpha_parses() {
        let v = Vehicle::from_toml_str(&alpha_text(), "alpha.toml").unwrap();
        assert_eq!(v.name, "alpha");
        assert_eq!(v.outriggers[2].body, 3);
        assert_eq!(v.outriggers[1].side, Side::Left);
        assert!((v.outriggers[0].beta0 - 32f64.to_radians()).abs() < 1e-15);
        assert_eq!(v.wheels[3].axle, Axle::Front);
        assert_eq!(
            v.nominal_p(),
            [2.0e7, 1.0e8, 3.2e7, 2.1e7, 9.0e5, 4.8e7, 2.9e7, 1.5e6, 1.0e6, 4.0e6]
        );
        assert!((v.ladder.elevation_rate_max - 3f64.to_radians()).abs() < 1e-15);
        assert!((v.ladder.elevation_min + 15f64.to_radians()).abs() < 1e-15);
        assert_eq!(v.sensors.plate_weight, 490.0);
        let d = v.vehicle_data();
        assert_eq!(d.outriggers[0].sigma, -1.0);
        assert!(d.wheels[0].rear && !d.wheels[2].rear);
    }

    #[test]
    fn malformed_files_name_file_and_key() {
        let a = alpha_text();
        let ob = "[[outrigger]]";
        let wb = "[[wheel]]";
        let cb = "[[chassis.body]]";
        #[rustfmt::skip]
        let table: Vec<(String, &str, &str)> = vec![
            (a.replace("kWF = 4.0e6", ""), "stiffness.kWF", "is missing"),
            (a.replace("[ladder]", "[ladders]"), "ladder", "is missing"),
            (edit(&a, cb, 0, "mass = 4400.0", "mass = \"heavy\""), "chassis.body[0].mass", "must be a number, got a string"),
            (edit(&a, ob, 2, "mass = 320.0", "mass = -3"), "outrigger[2].mass", "must be > 0, got -3"),
            (edit(&a, wb, 1, "preload = 20000.0", "preload = -1.0"), "wheel[1].preload", "must be >= 0, got -1"),
            (a.replace("lengths = [1.6, 1.4, 1.2, 2.6]", "lengths = [1.6, 0.0, 1.2, 2.6]"), "chassis.lengths[1]", "must be > 0, got 0"),
            (a.replace("lengths = [1.6, 1.4, 1.2, 2.6]", "lengths = [1.6, 1.4, 1.2]"), "chassis.lengths", "must have 4 entries, got 3"),
            (a.replace("kT = [3.2e7, 2.1e7, 9.0e5]", "kT = [3.2e7, -2.1e7, 9.0e5]"), "stiffness.kT[1]", "must be > 0, got -21000000"),
            (a.replace("kG = 1.0e8", "kG = 0.0"), "stiffness.kG", "must be > 0, got 0"),
            (a.replace("kL = 2.0e7", "kL = \"stiff\""), "stiffness.kL", "must be a number"),
            (edit(&a, ob, 1, "length = 2.3", "length = 0"), "outrigger[1].length", "must be > 0, got 0"),
            (edit(&a, cb, 0, "com = [0.0, 0.0, 0.9]", "com = [0.0, 0.9]"), "chassis.body[0].com", "must have 3 entries, got 2"),
            (edit(&a, cb, 1, "[0.0, 300.0, 0.0]", "[0.0, -300.0, 0.0]"), "chassis.body[1].inertia[1][1]", "must be > 0"),
            (edit(&a, cb, 1, "[0.0, 300.0, 0.0]", "[5.0, 300.0, 0.0]"), "chassis.body[1].inertia", "must be symmetric"),
            (drop_table(&a, ob, 3), "outrigger", "must have 4 entries, got 3"),
            (drop_table(&a, wb, 0), "wheel", "must have 4 entries, got 3"),
            (drop_table(&a, cb, 2), "chassis.body", "must have 4 entries, got 3"),
            (edit(&a, ob, 0, "name = \"RR\"", "name = \"RL\""), "outrigger[0].name", "must be \"RR\" (order RR, RL, FR, FL), got \"RL\""),
            (edit(&a, wb, 2, "name = \"FR\"", "name = \"FL\""), "wheel[2].name", "must be \"FR\""),
            (edit(&a, ob, 0, "body = 2", "body = 5"), "outrigger[0].body", "must be a body index 1..=4, got 5"),
            (edit(&a, wb, 3, "body = 4", "body = 0"), "wheel[3].body", "must be a body index 1..=4, got 0"),
            (edit(&a, ob, 1, "body = 2", "body = 2.0"), "outrigger[1].body", "must be an integer, got a number"),
            (edit(&a, ob, 1, "side = \"left\"", "side = \"up\""), "outrigger[1].side", "must be \"right\" or \"left\", got \"up\""),
            (edit(&a, wb, 2, "axle = \"front\"", "axle = \"middle\""), "wheel[2].axle", "must be \"rear\" or \"front\", got \"middle\""),
            (edit(&a, ob, 3, "beta0_deg = 32.0", "beta0 = 32.0"), "outrigger[3].beta0_deg", "is missing"),
            (a.replace("dG = 1.0e4", "dG = -1.0"), "damping.dG", "must be >= 0, got -1"),
            (a.replace("cage_mass = 280.0", "cage_mass = 0.0"), "ladder.cage_mass", "must be > 0, got 0"),
            (a.replace("length_max = 32.0", "length_max = 10.0"), "ladder.length_max", "must be >= length_min"),
            (a.replace("incl_period = 0.02", "incl_period = 0"), "sensors.incl_period", "must be > 0, got 0"),
            (a.replace("name = \"alpha\"", "name = 7"), "name", "must be a string, got an integer"),
            (a.replace("[[wheel]]", "[[wheels]]"), "wheel", "is missing"),
            (a.replace("[damping]", "[damping_x]").replace("\n[chassis]", "damping = 3\n[chassis]"), "damping", "must be a table, got an integer"),
        ];
        for (text, key, msg) in &table {
            match Vehicle::from_toml_str(text, "alpha.toml") {
                Err(LadderError::Vehicle {
                    file,
                    key: k,
                    msg: m,
                }) => {
                    assert_eq!(file, "alpha.toml");
                    assert_eq!(k, *key, "wrong key for '{msg}': {m}");
                    assert!(m.contains(msg), "{key}: message '{m}' lacks '{msg}'");
                    let shown = LadderError::Vehicle {
                        file,
                        key: k,
                        msg: m,
                    }
                    .to_string();
                    assert!(shown.starts_with(&format!("alpha.toml: {key} ")), "{shown}");
                }
                other => panic!("{key}: expected a vehicle error, got {other:?}"),
            }
        }
        // the example of the brief, verbatim
        let bad = edit(&a, ob, 2, "mass = 320.0", "mass = -3");
        let err = Vehicle::from_toml_str(&bad, "alpha.toml").unwrap_err();
        assert_eq!(
            err.to_string(),
            "alpha.toml: outrigger[2].mass must be > 0, got -3"
        );
    }

    #[test]
    fn syntax_errors_and_missing_files_name_the_file() {
        let err = Vehicle::from_toml_str("name = \"x\"\n[chassis\n", "broken.toml").unwrap_err();
        assert!(matches!(err, LadderError::File { .. }), "{err:?}");
        assert!(
            err.to_string()
                .starts_with("broken.toml: not a valid TOML file"),
            "{err}"
        );
        let err = Vehicle::from_path("/nonexistent/beta.toml").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/nonexistent/beta.toml: cannot read"),
            "{err}"
        );
    }
}
