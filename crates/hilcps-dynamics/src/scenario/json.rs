//! The scenario file: reading (field by field, so that every error names its field) and
//! printing (for a person to read and edit).

use super::{Scenario, SystemSpec};
use crate::error::{DynamicsError, Result};
use crate::linear::{BoxRegion, InputBounds, LinearSystem, named_box};
use crate::multirotor::Multirotor;
use gmm_core::{Method, Mixture};
use serde::de::DeserializeOwned;
use serde_json::{Map, Value, json};

/// The fields a scenario file may have, in the documented (and printed) order.
pub(super) const FIELDS: [&str; 14] = [
    "dt",
    "system",
    "initial",
    "horizon",
    "max_components",
    "start_time",
    "position_dims",
    "danger_zone",
    "input_bounds",
    "start_state",
    "obstacle",
    "lanes",
    "touch_pad",
    "reduction",
];

impl SystemSpec {
    fn to_json_value(&self) -> Value {
        match self {
            SystemSpec::Multirotor(m) => json!({ "multirotor": m }),
            SystemSpec::Matrices(s) => json!({ "A": s.a_rows(), "B": s.b_rows() }),
        }
    }
}

impl Scenario {
    /// Parses and validates a scenario file.
    pub fn from_json_str(text: &str) -> Result<Self> {
        let v: Value = serde_json::from_str(text).map_err(|e| DynamicsError::Json { message: e.to_string() })?;
        Self::from_json_value(&v)
    }

    /// Reads and validates a scenario from a JSON value.
    pub fn from_json_value(v: &Value) -> Result<Self> {
        let obj = v.as_object().ok_or_else(|| DynamicsError::InvalidField {
            field: "(top level)".into(),
            message: format!("expected an object, found {}", type_name(v)),
        })?;
        if let Some(k) = obj.keys().find(|k| !FIELDS.contains(&k.as_str())) {
            return Err(DynamicsError::UnknownField { field: k.clone(), expected: FIELDS.join(", ") });
        }
        let req = |f: &'static str| obj.get(f).ok_or(DynamicsError::MissingField { field: f });
        let dt: f64 = parse(req("dt")?, "dt")?;
        let system = parse_system(req("system")?)?;
        let initial = Mixture::from_json_value(req("initial")?.clone())
            .map_err(|source| DynamicsError::Mixture { field: "initial".into(), source })?;
        let horizon: f64 = parse(req("horizon")?, "horizon")?;
        let max_components: usize = parse(req("max_components")?, "max_components")?;
        let start_time: f64 = opt(obj, "start_time")?.unwrap_or(0.0);
        let position_dims: [usize; 2] = opt(obj, "position_dims")?.unwrap_or([0, 1]);
        let region = |f: &str| -> Result<Option<BoxRegion>> {
            opt::<BoxJson>(obj, f)?.map(|b| named_box(b.dims, b.lower, b.upper, f)).transpose()
        };
        let input_bounds = opt::<BoundsJson>(obj, "input_bounds")?
            .map(|b| InputBounds::named(b.lower, b.upper, "input_bounds"))
            .transpose()?;
        let s = Scenario {
            dt,
            system,
            initial,
            horizon,
            max_components,
            start_time,
            position_dims,
            danger_zone: region("danger_zone")?,
            input_bounds,
            start_state: opt(obj, "start_state")?,
            obstacle: region("obstacle")?,
            lanes: opt(obj, "lanes")?.unwrap_or_default(),
            touch_pad: region("touch_pad")?,
            reduction: reduction(obj)?,
        };
        s.validate()?;
        Ok(s)
    }

    /// The JSON form (every field written, optional ones only when present).
    pub fn to_json_value(&self) -> Value {
        let mut o = Map::new();
        o.insert("dt".into(), json!(self.dt));
        o.insert("system".into(), self.system.to_json_value());
        o.insert("initial".into(), self.initial.to_json_value());
        o.insert("horizon".into(), json!(self.horizon));
        o.insert("max_components".into(), json!(self.max_components));
        o.insert("start_time".into(), json!(self.start_time));
        o.insert("position_dims".into(), json!(self.position_dims));
        let mut put = |k: &str, v: Option<Value>| {
            if let Some(v) = v {
                o.insert(k.into(), v);
            }
        };
        let boxed = |b: &Option<BoxRegion>| b.as_ref().map(|b| serde_json::to_value(b).expect("finite box"));
        put("danger_zone", boxed(&self.danger_zone));
        put("input_bounds", self.input_bounds.as_ref().map(|b| serde_json::to_value(b).expect("finite bounds")));
        put("start_state", self.start_state.as_ref().map(|x| json!(x)));
        put("obstacle", boxed(&self.obstacle));
        put("lanes", Some(json!(self.lanes)));
        put("touch_pad", boxed(&self.touch_pad));
        // Written only when not the default, so that files without it print as before.
        put("reduction", (self.reduction != Method::Runnalls).then(|| json!(self.reduction.name())));
        Value::Object(o)
    }

    /// The JSON form for a person to read and edit: fields in the documented order, one
    /// a line (the initial mixture's means and covariances one component a line);
    /// numbers round-trip exactly.
    pub fn to_json_string(&self) -> String {
        let c = |v: &Value| serde_json::to_string(v).expect("a JSON value always serialises");
        let v = self.to_json_value();
        let mut lines = Vec::new();
        for key in FIELDS {
            let Some(val) = v.get(key) else { continue };
            let text = match key {
                "system" => match &self.system {
                    SystemSpec::Multirotor(m) => {
                        format!("{{\"multirotor\": {}}}", serde_json::to_string(m).expect("finite parameters"))
                    }
                    SystemSpec::Matrices(_) => c(val),
                },
                "initial" => {
                    let rows = |k: &str| {
                        val[k]
                            .as_array()
                            .expect("mixture JSON has arrays")
                            .iter()
                            .map(c)
                            .collect::<Vec<_>>()
                            .join(",\n      ")
                    };
                    format!(
                        "{{\n    \"weights\": {},\n    \"means\": [\n      {}\n    ],\n    \"covariances\": [\n      {}\n    ]\n  }}",
                        c(&val["weights"]),
                        rows("means"),
                        rows("covariances")
                    )
                }
                "danger_zone" | "obstacle" | "touch_pad" => {
                    let b = |k: &str| c(&val[k]);
                    format!("{{\"dims\": {}, \"lower\": {}, \"upper\": {}}}", b("dims"), b("lower"), b("upper"))
                }
                "input_bounds" => format!("{{\"lower\": {}, \"upper\": {}}}", c(&val["lower"]), c(&val["upper"])),
                _ => c(val),
            };
            lines.push(format!("  \"{key}\": {text}"));
        }
        format!("{{\n{}\n}}\n", lines.join(",\n"))
    }
}

impl serde::Serialize for Scenario {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_json_value().serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for Scenario {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        Scenario::from_json_value(&v).map_err(serde::de::Error::custom)
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxJson {
    #[serde(default = "default_dims")]
    dims: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

fn default_dims() -> Vec<usize> {
    vec![0, 1]
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsJson {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn parse<T: DeserializeOwned>(v: &Value, field: &str) -> Result<T> {
    T::deserialize(v).map_err(|e| DynamicsError::InvalidField { field: field.into(), message: e.to_string() })
}

fn opt<T: DeserializeOwned>(obj: &Map<String, Value>, field: &str) -> Result<Option<T>> {
    obj.get(field).map(|v| parse(v, field)).transpose()
}

fn parse_system(v: &Value) -> Result<SystemSpec> {
    let Some(obj) = v.as_object() else {
        return Err(DynamicsError::UnknownSystemKind { found: type_name(v).into() });
    };
    let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    match keys.as_slice() {
        ["multirotor"] => {
            let m: Multirotor = parse(&obj["multirotor"], "system.multirotor")?;
            m.validate("system.multirotor")?;
            Ok(SystemSpec::Multirotor(m))
        }
        _ if obj.contains_key("A") || obj.contains_key("B") => {
            if let Some(k) = keys.iter().find(|k| **k != "A" && **k != "B") {
                return Err(DynamicsError::UnknownField { field: format!("system.{k}"), expected: "A, B".into() });
            }
            let a_v = obj.get("A").ok_or(DynamicsError::MissingField { field: "system.A" })?;
            let b_v = obj.get("B").ok_or(DynamicsError::MissingField { field: "system.B" })?;
            let a: Vec<Vec<f64>> = parse(a_v, "system.A")?;
            let b: Vec<Vec<f64>> = parse(b_v, "system.B")?;
            Ok(SystemSpec::Matrices(LinearSystem::from_rows_named(&a, &b, "system.A", "system.B")?))
        }
        [] => Err(DynamicsError::UnknownSystemKind { found: "an empty object".into() }),
        _ => Err(DynamicsError::UnknownSystemKind {
            found: format!("with keys {}", keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")),
        }),
    }
}

/// The optional `reduction` field: a method's name (see [`Method::name`]).
fn reduction(obj: &Map<String, Value>) -> Result<Method> {
    match opt::<String>(obj, "reduction")? {
        None => Ok(Method::Runnalls),
        Some(name) => Method::from_name(&name).map_err(|e| DynamicsError::InvalidField {
            field: "reduction".into(),
            message: e.to_string().trim_start_matches("invalid argument: ").to_string(),
        }),
    }
}
