//! Scenario JSON: defaults, round trips, minimal files and clear errors for bad ones.

use hilcps_dynamics::{DynamicsError, InputBounds, Multirotor, Scenario, SystemSpec, step_of};
use hilcps_dynamics::{PAPER_START_STATE, paper_initial_mixture};
use serde_json::{Value, json};

fn default_value() -> Value {
    Scenario::paper_default().to_json_value()
}

fn with(mut v: Value, key: &str, new: Value) -> Value {
    v[key] = new;
    v
}

fn without(mut v: Value, key: &str) -> Value {
    v.as_object_mut().unwrap().remove(key);
    v
}

fn err(v: &Value) -> DynamicsError {
    Scenario::from_json_value(v).unwrap_err()
}

const MINIMAL: &str = r#"{
    "dt": 0.1,
    "system": {"A": [[1.0, 0.1], [0.0, 1.0]], "B": [[0.0], [0.1]]},
    "initial": {"weights": [1.0], "means": [[0.0, 1.0]], "covariances": [[[1.0, 0.0], [0.0, 1.0]]]},
    "horizon": 2.0,
    "max_components": 4
}"#;

#[test]
fn paper_default_is_valid_and_documented() {
    let s = Scenario::paper_default();
    s.validate().unwrap();
    assert_eq!(s.dt, 0.04);
    assert_eq!(s.system, SystemSpec::Multirotor(Multirotor::paper()));
    assert_eq!(s.max_components, 16);
    assert_eq!(s.horizon, 4.0);
    assert_eq!(s.horizon_steps(), 100);
    assert_eq!(s.input_bounds, Some(InputBounds::paper()));
    assert_eq!(s.start_state.as_deref(), Some(&PAPER_START_STATE[..]));
    assert!(s.start_state.as_ref().unwrap()[4] < 0.0, "descent is vy < 0");
    // Lanes are wider than the initial position spread (sd sqrt(1.5) ~ 1.22 m).
    let widths: Vec<f64> = s.lanes.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(widths.iter().all(|w| *w > 4.0 * 1.5f64.sqrt()), "{widths:?}");
    // The obstacle is below the start, inside the danger zone, above the touch pad.
    let (obs, zone, pad) = (s.obstacle.unwrap(), s.danger_zone.unwrap(), s.touch_pad.unwrap());
    assert!(obs.upper()[1] < PAPER_START_STATE[1] && obs.lower()[1] > pad.upper()[1]);
    for i in 0..2 {
        assert!(zone.lower()[i] <= obs.lower()[i] && obs.upper()[i] <= zone.upper()[i]);
    }
}

#[test]
fn paper_initial_mixture_is_eqs_19_20() {
    let x0 = PAPER_START_STATE;
    let m = paper_initial_mixture(&x0);
    assert_eq!(m.weights(), &[1.0 / 3.0; 3]);
    let offsets = [[0.0; 6], [1.0, 1.0, 0.1, 1.0, 1.0, 0.05], [-1.0, 1.0, -0.1, -1.0, -1.0, -0.05]];
    let diag = [1.5, 1.5, 0.05, 1.0, 2.0, 0.05];
    for (g, off) in m.components().iter().zip(offsets) {
        for i in 0..6 {
            assert_eq!(g.mean()[i], x0[i] + off[i]);
            for j in 0..6 {
                assert_eq!(g.cov_entry(i, j), if i == j { diag[i] } else { 0.0 });
            }
        }
    }
}

#[test]
fn report_times_round_half_up() {
    let s = Scenario::paper_default();
    assert_eq!(s.step_of(1.5), 38);
    assert!((s.time_of(38) - 1.52).abs() < 1e-12);
    assert_eq!(s.step_of(3.0), 75);
    assert_eq!(s.step_of(4.0), 100);
    assert_eq!(s.step_of(4.48), 112);
    assert_eq!(s.step_of(0.0), 0);
    assert_eq!(step_of(0.05, 0.1), 1);
    assert_eq!(step_of(0.25, 0.1), 3);
    assert_eq!(step_of(0.149, 0.1), 1);
    assert_eq!(step_of(0.151, 0.1), 2);
    assert_eq!(step_of(-1.0, 0.1), 0);
    assert_eq!(step_of(f64::NAN, 0.1), 0);
    // Time is computed, not accumulated.
    assert_eq!(s.time_of(100), 100.0 * 0.04);
}

#[test]
fn json_round_trips_exactly() {
    let s = Scenario::paper_default();
    let text = s.to_json_string();
    let back = Scenario::from_json_str(&text).unwrap();
    assert_eq!(back, s);
    assert_eq!(back.to_json_string(), text);
    // Through serde too.
    let via_serde: Scenario = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    assert_eq!(via_serde, s);
    // A general linear system round-trips as matrices.
    let m = Scenario::from_json_str(MINIMAL).unwrap();
    assert_eq!(Scenario::from_json_str(&m.to_json_string()).unwrap(), m);
}

#[test]
fn the_printed_form_has_the_documented_shape() {
    let v = default_value();
    assert_eq!(
        v["system"],
        json!({"multirotor": {"g": 9.8, "mass": 0.25, "inertia": 0.01, "k1": -0.1, "k2": -1.0, "k3": -30.0}})
    );
    assert_eq!(v["danger_zone"], json!({"dims": [0, 1], "lower": [-1.5, 2.5], "upper": [1.5, 5.0]}));
    assert_eq!(v["input_bounds"], json!({"lower": [-0.5, -1.7], "upper": [0.5, 1.7]}));
    assert_eq!(v["initial"]["weights"].as_array().unwrap().len(), 3);
}

#[test]
fn minimal_file_gets_documented_defaults() {
    let s = Scenario::from_json_str(MINIMAL).unwrap();
    assert_eq!(s.start_time, 0.0);
    assert_eq!(s.position_dims, [0, 1]);
    assert_eq!(s.danger_zone, None);
    assert_eq!(s.input_bounds, None);
    assert_eq!(s.obstacle, None);
    assert_eq!(s.touch_pad, None);
    assert!(s.lanes.is_empty());
    assert_eq!(s.start_state_or_mean(), vec![0.0, 1.0]);
    assert_eq!(s.horizon_steps(), 20);
    assert_eq!(s.state_names(), vec!["x0", "x1"]);
    assert_eq!(s.input_names(), vec!["u0"]);
    let sys = s.linear_system().unwrap();
    assert_eq!((sys.state_dim(), sys.input_dim()), (2, 1));
    // Multirotor parameters default to Table 1 one by one.
    let v = with(default_value(), "system", json!({"multirotor": {"mass": 0.5}}));
    let s = Scenario::from_json_value(&v).unwrap();
    assert_eq!(s.multirotor(), Some(&Multirotor { mass: 0.5, ..Multirotor::paper() }));
    // Box dims default to [0, 1].
    let v = with(default_value(), "obstacle", json!({"lower": [0.0, 0.0], "upper": [1.0, 1.0]}));
    assert_eq!(Scenario::from_json_value(&v).unwrap().obstacle.unwrap().dims(), &[0, 1]);
}

#[test]
fn missing_required_fields_are_named() {
    for f in ["dt", "system", "initial", "horizon", "max_components"] {
        let e = err(&without(default_value(), f));
        assert_eq!(e, DynamicsError::MissingField { field: f });
        assert_eq!(e.to_string(), format!("missing required field `{f}`"));
    }
    let e = err(&with(default_value(), "system", json!({"A": [[1.0]]})));
    assert_eq!(e, DynamicsError::MissingField { field: "system.B" });
}

#[test]
fn unknown_system_kind_is_a_clear_error() {
    let e = err(&with(default_value(), "system", json!({"quadrotor": {}})));
    assert!(matches!(e, DynamicsError::UnknownSystemKind { .. }));
    let msg = e.to_string();
    assert!(msg.contains("`quadrotor`") && msg.contains("multirotor") && msg.contains("\"A\""), "{msg}");
    let e = err(&with(default_value(), "system", json!("multirotor")));
    assert!(e.to_string().contains("unknown system kind a string"), "{e}");
    let e = err(&with(default_value(), "system", json!({})));
    assert!(matches!(e, DynamicsError::UnknownSystemKind { .. }));
    let e = err(&with(default_value(), "system", json!({"multirotor": {"mas": 0.3}})));
    assert!(e.to_string().contains("system.multirotor") && e.to_string().contains("mas"), "{e}");
}

#[test]
fn wrong_shapes_are_named() {
    let v = |s: Value| with(default_value(), "system", s);
    // A not square.
    let e = err(&v(json!({"A": [[1.0, 0.0], [0.0]], "B": [[1.0], [1.0]]})));
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "system.A"), "{e}");
    // B rows disagree with A.
    let e = err(&v(json!({"A": [[1.0, 0.0], [0.0, 1.0]], "B": [[1.0]]})));
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "system.B"), "{e}");
    // Ragged B.
    let e = err(&v(json!({"A": [[1.0, 0.0], [0.0, 1.0]], "B": [[1.0], [1.0, 2.0]]})));
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "system.B"), "{e}");
    // Initial mixture of the wrong dimension for the system (6 states).
    let mut m: Value = serde_json::from_str(MINIMAL).unwrap();
    m["system"] = json!({"multirotor": {}});
    let e = Scenario::from_json_value(&m).unwrap_err();
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "initial"), "{e}");
    assert!(e.to_string().contains("dimension 6"), "{e}");
    // Input bounds, start state, boxes.
    let e = err(&with(default_value(), "input_bounds", json!({"lower": [-1.0], "upper": [1.0]})));
    assert!(e.to_string().contains("input_bounds"), "{e}");
    let e = err(&with(default_value(), "start_state", json!([0.0, 1.0])));
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "start_state"), "{e}");
    let e = err(&with(default_value(), "danger_zone", json!({"dims": [0, 1], "lower": [0.0], "upper": [1.0, 1.0]})));
    assert!(e.to_string().contains("danger_zone.lower"), "{e}");
    let e = err(&with(default_value(), "obstacle", json!({"dims": [0, 9], "lower": [0.0, 0.0], "upper": [1.0, 1.0]})));
    assert!(e.to_string().contains("obstacle.dims") && e.to_string().contains("out of range"), "{e}");
    let e = err(&with(default_value(), "position_dims", json!([0, 0])));
    assert!(e.to_string().contains("position_dims"), "{e}");
    // A bad mixture names `initial` and the component.
    let mut v = default_value();
    v["initial"]["means"][1] = json!([1.0, 2.0]);
    let e = err(&v);
    assert!(e.to_string().contains("initial") && e.to_string().contains("component 1"), "{e}");
}

#[test]
fn bad_values_are_named() {
    let e = err(&with(default_value(), "dt", json!(0.0)));
    assert!(e.to_string().contains("`dt`"), "{e}");
    let e = err(&with(default_value(), "horizon", json!(-1.0)));
    assert!(e.to_string().contains("`horizon`"), "{e}");
    // A horizon whose step count could not be held is refused, not left to overflow.
    let e = err(&with(default_value(), "horizon", json!(1e300)));
    assert!(matches!(&e, DynamicsError::InvalidValue { field, .. } if field == "horizon"), "{e}");
    assert!(e.to_string().contains("more than 1000000 steps"), "{e}");
    let e = err(&with(default_value(), "max_components", json!(0)));
    assert!(e.to_string().contains("`max_components`"), "{e}");
    let e = err(&with(default_value(), "max_components", json!(2.5)));
    assert!(matches!(&e, DynamicsError::InvalidField { field, .. } if field == "max_components"), "{e}");
    let e = err(&with(default_value(), "dt", json!("0.04")));
    assert!(matches!(&e, DynamicsError::InvalidField { field, .. } if field == "dt"), "{e}");
    let e = err(&with(default_value(), "horizon", Value::Null));
    assert!(matches!(&e, DynamicsError::InvalidField { field, .. } if field == "horizon"), "{e}");
    let e =
        err(&with(default_value(), "danger_zone", json!({"dims": [0, 1], "lower": [2.0, 0.0], "upper": [1.0, 1.0]})));
    assert!(e.to_string().contains("danger_zone") && e.to_string().contains("above"), "{e}");
    let e = err(&with(default_value(), "system", json!({"multirotor": {"inertia": -0.01}})));
    assert!(e.to_string().contains("system.multirotor.inertia"), "{e}");
    let e = err(&with(default_value(), "danger-zone", json!({})));
    assert!(matches!(&e, DynamicsError::UnknownField { field, .. } if field == "danger-zone"), "{e}");
    let e = err(&json!([1, 2]));
    assert!(e.to_string().contains("expected an object"), "{e}");
}

#[test]
fn non_finite_values_are_rejected() {
    // JSON has no NaN or infinity: an overflowing literal is a parse error with a position.
    let text = MINIMAL.replace("\"horizon\": 2.0", "\"horizon\": 1e999");
    let e = Scenario::from_json_str(&text).unwrap_err();
    assert!(matches!(e, DynamicsError::Json { .. }), "{e}");
    assert!(e.to_string().contains("line"), "{e}");
    let text = MINIMAL.replace("[[1.0, 0.1]", "[[NaN, 0.1]");
    assert!(matches!(Scenario::from_json_str(&text), Err(DynamicsError::Json { .. })));
    // Built in code, validation catches them and names the field.
    let mut s = Scenario::paper_default();
    s.start_state = Some(vec![0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]);
    let e = s.validate().unwrap_err();
    assert_eq!(e.to_string(), "field `start_state`: non-finite value at entry 1");
    let mut s = Scenario::paper_default();
    s.system = SystemSpec::Multirotor(Multirotor { k3: f64::INFINITY, ..Multirotor::paper() });
    assert!(s.validate().unwrap_err().to_string().contains("system.multirotor.k3"));
    let mut s = Scenario::paper_default();
    s.horizon = f64::NAN;
    assert!(s.validate().unwrap_err().to_string().contains("horizon"));
    let mut s = Scenario::paper_default();
    s.lanes.push(f64::INFINITY);
    assert!(s.validate().unwrap_err().to_string().contains("lanes"));
    assert!(InputBounds::new(vec![f64::NAN], vec![1.0]).is_err());
}

#[test]
fn syntax_errors_have_a_position() {
    let e = Scenario::from_json_str("{\"dt\": 0.04,\n \"system\" }").unwrap_err();
    assert!(matches!(e, DynamicsError::Json { .. }));
    assert!(e.to_string().contains("line 2"), "{e}");
}
