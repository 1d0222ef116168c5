//! The scenario's optional `reduction` field: read, written only when not the default,
//! and a bad name refused naming the field.

use gmm_core::Method;
use hilcps_dynamics::{DynamicsError, Scenario};
use serde_json::json;

#[test]
fn the_reduction_field_is_read_and_round_trips() {
    let default = Scenario::paper_default();
    assert_eq!(default.reduction, Method::Runnalls);
    // Not written when the default, so files without it print as before.
    assert!(default.to_json_value().get("reduction").is_none());
    for m in Method::ALL {
        let mut v = default.to_json_value();
        v["reduction"] = json!(m.name());
        let s = Scenario::from_json_value(&v).unwrap();
        assert_eq!(s.reduction, m);
        assert_eq!(Scenario::from_json_str(&s.to_json_string()).unwrap(), s);
    }
}

#[test]
fn an_unknown_reduction_is_an_error_naming_the_field() {
    let mut v = Scenario::paper_default().to_json_value();
    v["reduction"] = json!("kmeans");
    let e = Scenario::from_json_value(&v).unwrap_err();
    assert!(matches!(&e, DynamicsError::InvalidField { field, .. } if field == "reduction"), "{e}");
    assert!(
        e.to_string().starts_with("field `reduction`: unknown reduction method \"kmeans\" (known: runnalls,"),
        "{e}"
    );
    v["reduction"] = json!(3);
    let e = Scenario::from_json_value(&v).unwrap_err();
    assert!(e.to_string().contains("reduction"), "{e}");
}
