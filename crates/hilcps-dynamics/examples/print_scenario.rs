//! Prints the default scenario's JSON (what `hilcps scenario` prints) and a few error
//! messages for bad files.
use hilcps_dynamics::Scenario;
fn main() {
    let s = Scenario::paper_default();
    println!("{}", s.to_json_string());
    let mut v = s.to_json_value();
    for (k, new) in [
        ("system", serde_json::json!({"quadrotor": {}})),
        ("system", serde_json::json!({"A": [[1.0, 2.0], [3.0]], "B": [[1.0], [1.0]]})),
        ("dt", serde_json::json!("fast")),
        ("max_components", serde_json::json!(-3)),
    ] {
        let old = v[k].clone();
        v[k] = new;
        eprintln!("{}", Scenario::from_json_value(&v).unwrap_err());
        v[k] = old;
    }
    v.as_object_mut().unwrap().remove("horizon");
    eprintln!("{}", Scenario::from_json_value(&v).unwrap_err());
}
