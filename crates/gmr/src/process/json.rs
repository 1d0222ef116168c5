//! The process in a model file (JSON), and its report.

use super::{Candidate, InputProcess, LatentProcess, LatentProcessParts, ProcessReport, ScaleClass};
use crate::error::GmrError;
use gmm_core::Mixture;
use serde_json::{Map, Value, json};

fn bad(field: &str, reason: impl Into<String>) -> GmrError {
    GmrError::InvalidProcess { field: field.into(), reason: reason.into() }
}

fn numbers(v: &Value, field: &str) -> Result<Vec<f64>, GmrError> {
    let a = v.as_array().ok_or_else(|| bad(field, "expected an array of numbers"))?;
    a.iter()
        .enumerate()
        .map(|(i, x)| x.as_f64().ok_or_else(|| bad(field, format!("entry {i} is not a number"))))
        .collect()
}

/// Nested arrays of numbers of a fixed depth flattened row-major, with the size of each
/// level checked against `shape`.
fn nested(v: &Value, field: &str, shape: &[usize]) -> Result<Vec<f64>, GmrError> {
    if shape.len() == 1 {
        let x = numbers(v, field)?;
        if x.len() != shape[0] {
            return Err(bad(field, format!("{} entries, expected {}", x.len(), shape[0])));
        }
        return Ok(x);
    }
    let a = v.as_array().ok_or_else(|| bad(field, "expected an array"))?;
    if a.len() != shape[0] {
        return Err(bad(field, format!("{} entries, expected {}", a.len(), shape[0])));
    }
    let mut out = Vec::new();
    for (i, x) in a.iter().enumerate() {
        out.extend(nested(x, &format!("{field}[{i}]"), &shape[1..])?);
    }
    Ok(out)
}

impl InputProcess {
    /// The JSON form: `{"kind": "independent"}` or `{"kind": "latent", "knots", "factors",
    /// "loadings" (knots x inputs x factors), "remainder_variance" (knots x inputs),
    /// "ar_rate", "ar_share", "ar_slow_rate", "prior" (a mixture, or null)}` and, with
    /// more than the unit class, `"scale_classes": [{"weight", "scale"}, ..]`. A file
    /// without `"ar_slow_rate"` (written before the increments remainder) reads as
    /// AR(1) remainders; one without `"scale_classes"` as one class of scale 1. A
    /// positive `"condition_interval"` (seconds) is written; a file without it
    /// conditions on every row.
    pub fn to_json_value(&self) -> Value {
        match self {
            InputProcess::Independent => json!({"kind": "independent"}),
            InputProcess::Latent(p) => {
                let parts = p.parts();
                let (g, m, r) = (parts.knots.len(), p.inputs(), parts.factors);
                let loadings: Vec<Vec<Vec<f64>>> = (0..g)
                    .map(|i| (0..m).map(|d| parts.loadings[(i * m + d) * r..(i * m + d + 1) * r].to_vec()).collect())
                    .collect();
                let variance: Vec<Vec<f64>> =
                    (0..g).map(|i| parts.remainder_variance[i * m..(i + 1) * m].to_vec()).collect();
                let mut v = json!({
                    "kind": "latent",
                    "knots": parts.knots,
                    "factors": r,
                    "loadings": loadings,
                    "remainder_variance": variance,
                    "ar_rate": parts.ar_rate,
                    "ar_share": parts.ar_share,
                    "ar_slow_rate": parts.ar_slow_rate,
                    "prior": parts.prior.as_ref().map(Mixture::to_json_value),
                });
                if p.scale_classes() != [ScaleClass::ONE] {
                    v["scale_classes"] = p
                        .scale_classes()
                        .iter()
                        .map(|c| json!({"weight": c.weight, "scale": c.scale}))
                        .collect::<Vec<_>>()
                        .into();
                }
                if parts.condition_interval > 0.0 {
                    v["condition_interval"] = parts.condition_interval.into();
                }
                v
            }
        }
    }

    /// Reads the JSON form (other keys, such as a `"selection"` report, are ignored).
    /// Errors name the field.
    pub fn from_json_value(v: &Value) -> Result<Self, GmrError> {
        let o = v.as_object().ok_or_else(|| bad("(input_process)", "expected an object"))?;
        match o.get("kind").and_then(Value::as_str) {
            Some("independent") => Ok(InputProcess::Independent),
            Some("latent") => Ok(InputProcess::Latent(Box::new(latent(o)?))),
            Some(k) => Err(bad("kind", format!("unknown kind {k:?} (expected \"independent\" or \"latent\")"))),
            None => Err(bad("kind", "missing (expected \"independent\" or \"latent\")")),
        }
    }
}

fn latent(o: &Map<String, Value>) -> Result<LatentProcess, GmrError> {
    let get = |k: &str| o.get(k).ok_or_else(|| bad(k, "missing"));
    let knots = numbers(get("knots")?, "knots")?;
    let factors = get("factors")?.as_u64().ok_or_else(|| bad("factors", "expected a whole number"))? as usize;
    let ar_rate = numbers(get("ar_rate")?, "ar_rate")?;
    let (g, m) = (knots.len(), ar_rate.len());
    let loadings = nested(get("loadings")?, "loadings", &[g, m, factors])?;
    let remainder_variance = nested(get("remainder_variance")?, "remainder_variance", &[g, m])?;
    let ar_share = numbers(get("ar_share")?, "ar_share")?;
    let ar_slow_rate = match o.get("ar_slow_rate") {
        None => vec![0.0; m],
        Some(v) => numbers(v, "ar_slow_rate")?,
    };
    let prior = match o.get("prior") {
        None | Some(Value::Null) => None,
        Some(p) => Some(Mixture::from_json_value(p.clone()).map_err(|e| bad("prior", e.to_string()))?),
    };
    let scale_classes = match o.get("scale_classes") {
        None | Some(Value::Null) => Vec::new(),
        Some(v) => {
            let a = v.as_array().ok_or_else(|| bad("scale_classes", "expected an array of {weight, scale}"))?;
            a.iter()
                .enumerate()
                .map(|(i, c)| {
                    let num = |k: &str| {
                        c.get(k)
                            .and_then(Value::as_f64)
                            .ok_or_else(|| bad(&format!("scale_classes[{i}].{k}"), "expected a number"))
                    };
                    Ok(ScaleClass { weight: num("weight")?, scale: num("scale")? })
                })
                .collect::<Result<_, GmrError>>()?
        }
    };
    let condition_interval = match o.get("condition_interval") {
        None | Some(Value::Null) => 0.0,
        Some(v) => v.as_f64().ok_or_else(|| bad("condition_interval", "expected a number (seconds)"))?,
    };
    LatentProcess::new(LatentProcessParts {
        knots,
        loadings,
        factors,
        remainder_variance,
        ar_rate,
        ar_share,
        ar_slow_rate,
        prior,
        scale_classes,
        condition_interval,
    })
}

impl Candidate {
    /// `{"name", "factors", "prior", "remainder", "scale_spread", "condition_interval",
    /// "cv_integral_score", "cv_lookahead_score", "cv_score", "cv_gain", "cv_gain_se"}`.
    pub fn to_json_value(&self) -> Value {
        json!({"name": self.name, "factors": self.factors, "prior": self.prior.map(|p| p.name()),
               "remainder": self.remainder.name(), "scale_spread": self.scale_spread,
               "condition_interval": self.condition_interval,
               "cv_integral_score": self.cv_integral_score,
               "cv_lookahead_score": self.cv_lookahead_score, "cv_score": self.cv_score,
               "cv_gain": self.cv_gain, "cv_gain_se": self.cv_gain_se})
    }
}

impl ProcessReport {
    /// `{"chosen", "folds", "trials", "rows", "knots", "candidates": [..]}`, the chosen
    /// candidate by name.
    pub fn to_json_value(&self) -> Value {
        json!({
            "chosen": self.candidates[self.chosen].name,
            "score": "the mean of two held-out log scores over k folds of trials, in nats per integral: each \
                      input's running integrals of order 1-3 at the trial's quarters from its start, and of order \
                      1-2 over the next quarter of the trial given its inputs so far, at a quarter and at half",
            "folds": self.folds, "trials": self.trials, "rows": self.rows, "knots": self.knots,
            "candidates": self.candidates.iter().map(Candidate::to_json_value).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gmm_core::Gaussian;

    #[test]
    fn a_latent_process_round_trips_and_bad_fields_are_named() {
        let p = InputProcess::Latent(Box::new(
            LatentProcess::new(LatentProcessParts {
                knots: vec![0.0, 1.0],
                loadings: vec![1.0, 2.0, 3.0, 4.0],
                factors: 1,
                remainder_variance: vec![0.5, 0.25, 0.5, 0.125],
                ar_rate: vec![3.0, 1.0],
                ar_share: vec![0.0, 0.9],
                ar_slow_rate: vec![0.0, 0.5],
                prior: Some(Mixture::single(Gaussian::new(vec![0.1], vec![1.0]).unwrap())),
                scale_classes: vec![],
                condition_interval: 0.0,
            })
            .unwrap(),
        ));
        let v = p.to_json_value();
        assert_eq!(InputProcess::from_json_value(&v).unwrap(), p);
        let mut broken = v.clone();
        broken["loadings"][1] = json!([[1.0], [2.0], [3.0]]);
        let e = InputProcess::from_json_value(&broken).unwrap_err();
        assert_eq!(e.to_string(), "input process, field `loadings[1]`: 3 entries, expected 2");
        assert!(v.get("scale_classes").is_none(), "the unit class is not written");
        let mut scaled = v.clone();
        scaled["scale_classes"] = json!([{"weight": 0.5, "scale": 0.4}, {"weight": 0.5, "scale": 1.6}]);
        let read = InputProcess::from_json_value(&scaled).unwrap();
        let classes = read.latent().unwrap().scale_classes().to_vec();
        assert_eq!(classes, [ScaleClass { weight: 0.5, scale: 0.4 }, ScaleClass { weight: 0.5, scale: 1.6 }]);
        assert_eq!(InputProcess::from_json_value(&read.to_json_value()).unwrap(), read);
        scaled["scale_classes"][1]["weight"] = json!(0.4);
        let e = InputProcess::from_json_value(&scaled).unwrap_err();
        assert!(e.to_string().contains("`scale_classes`: the weights sum to 0.9"), "{e}");
        scaled["scale_classes"][1]["scale"] = json!("big");
        let e = InputProcess::from_json_value(&scaled).unwrap_err();
        assert!(e.to_string().contains("`scale_classes[1].scale`: expected a number"), "{e}");
        assert!(v.get("condition_interval").is_none(), "conditioning on every row is not written");
        let mut thinned = v.clone();
        thinned["condition_interval"] = json!(0.1);
        let read = InputProcess::from_json_value(&thinned).unwrap();
        assert_eq!(read.latent().unwrap().parts().condition_interval, 0.1);
        assert_eq!(InputProcess::from_json_value(&read.to_json_value()).unwrap(), read);
        thinned["condition_interval"] = json!("often");
        let e = InputProcess::from_json_value(&thinned).unwrap_err();
        assert!(e.to_string().contains("`condition_interval`: expected a number"), "{e}");
        assert_eq!(InputProcess::from_json_value(&json!({"kind": "independent"})).unwrap(), InputProcess::Independent);
        let e = InputProcess::from_json_value(&json!({"kind": "ar"})).unwrap_err();
        assert!(e.to_string().contains("unknown kind \"ar\""), "{e}");
    }
}
