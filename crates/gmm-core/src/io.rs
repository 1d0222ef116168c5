//! Mixture files: JSON with scikit-learn's field names, and postcard bytes (the formats:
//! the crate docs, "Files").

use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::mixture::Mixture;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Covariances as a human-readable file may give them.
#[derive(Deserialize)]
#[serde(untagged)]
enum CovarianceForm {
    Full(Vec<Vec<Vec<f64>>>),
    Diagonal(Vec<Vec<f64>>),
    Spherical(Vec<f64>),
}

/// The JSON form, as read.
#[derive(Deserialize)]
struct MixtureJsonIn {
    #[serde(alias = "weights_")]
    weights: Vec<f64>,
    #[serde(alias = "means_")]
    means: Vec<Vec<f64>>,
    #[serde(alias = "covariances_")]
    covariances: CovarianceForm,
}

/// The strict form: JSON as written, and postcard both ways.
#[derive(Serialize, Deserialize)]
struct MixtureRepr {
    weights: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Vec<Vec<f64>>>,
}

impl MixtureRepr {
    fn from_mixture(m: &Mixture) -> Self {
        let d = m.dim();
        MixtureRepr {
            weights: m.weights().to_vec(),
            means: m.components().iter().map(|g| g.mean().to_vec()).collect(),
            covariances: m
                .components()
                .iter()
                .map(|g| g.covariance().chunks_exact(d).map(<[f64]>::to_vec).collect())
                .collect(),
        }
    }

    fn into_mixture(self) -> Result<Mixture> {
        let full = self
            .covariances
            .into_iter()
            .enumerate()
            .map(|(k, rows)| flatten_square(rows, k))
            .collect::<Result<Vec<_>>>()?;
        build(self.weights, self.means, full)
    }
}

impl MixtureJsonIn {
    fn into_mixture(self) -> Result<Mixture> {
        let k = self.means.len();
        let d = self.means.first().map_or(0, Vec::len);
        let full: Vec<Vec<f64>> = match self.covariances {
            CovarianceForm::Full(c) => {
                c.into_iter().enumerate().map(|(k, rows)| flatten_square(rows, k)).collect::<Result<_>>()?
            }
            CovarianceForm::Diagonal(c) => c
                .into_iter()
                .enumerate()
                .map(|(k, diag)| {
                    if diag.len() != d {
                        return Err(GmmError::DimensionMismatch {
                            what: format!("diagonal covariance of component {k}"),
                            expected: d,
                            found: diag.len(),
                        });
                    }
                    Ok(diagonal_matrix(&diag))
                })
                .collect::<Result<_>>()?,
            CovarianceForm::Spherical(c) => c.into_iter().map(|v| diagonal_matrix(&vec![v; d])).collect(),
        };
        if full.len() != k {
            return Err(GmmError::DimensionMismatch {
                what: "covariances (one per component)".into(),
                expected: k,
                found: full.len(),
            });
        }
        build(self.weights, self.means, full)
    }
}

fn diagonal_matrix(diag: &[f64]) -> Vec<f64> {
    let d = diag.len();
    let mut m = vec![0.0; d * d];
    for (i, v) in diag.iter().enumerate() {
        m[i * d + i] = *v;
    }
    m
}

/// Row-major flattening of a square matrix given as rows.
fn flatten_square(rows: Vec<Vec<f64>>, k: usize) -> Result<Vec<f64>> {
    let d = rows.len();
    let mut out = Vec::with_capacity(d * d);
    for (r, row) in rows.into_iter().enumerate() {
        if row.len() != d {
            return Err(GmmError::DimensionMismatch {
                what: format!("row {r} of covariance of component {k}"),
                expected: d,
                found: row.len(),
            });
        }
        out.extend(row);
    }
    Ok(out)
}

fn build(weights: Vec<f64>, means: Vec<Vec<f64>>, covs: Vec<Vec<f64>>) -> Result<Mixture> {
    if means.is_empty() {
        return Err(GmmError::EmptyMixture);
    }
    if covs.len() != means.len() {
        return Err(GmmError::DimensionMismatch {
            what: "covariances (one per component)".into(),
            expected: means.len(),
            found: covs.len(),
        });
    }
    let d = means[0].len();
    let comps = means
        .into_iter()
        .zip(covs)
        .enumerate()
        .map(|(k, (m, c))| {
            if m.len() != d {
                return Err(GmmError::DimensionMismatch {
                    what: format!("mean of component {k}"),
                    expected: d,
                    found: m.len(),
                });
            }
            if c.len() != d * d {
                return Err(GmmError::DimensionMismatch {
                    what: format!("covariance of component {k} (rows)"),
                    expected: d,
                    found: (c.len() as f64).sqrt() as usize,
                });
            }
            Gaussian::with_name(m, c, &format!("of component {k}"))
        })
        .collect::<Result<Vec<_>>>()?;
    Mixture::new(weights, comps)
}

impl Serialize for Mixture {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        MixtureRepr::from_mixture(self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for Mixture {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        // Only self-describing formats can tell the covariance forms apart.
        let m = if d.is_human_readable() {
            MixtureJsonIn::deserialize(d)?.into_mixture()
        } else {
            MixtureRepr::deserialize(d)?.into_mixture()
        };
        m.map_err(serde::de::Error::custom)
    }
}

impl Mixture {
    /// Parses the JSON form (see the crate docs, "Files"). Errors name the line and column of
    /// a syntax error, or the component and field of an invalid value.
    pub fn from_json_str(text: &str) -> Result<Mixture> {
        let raw: MixtureJsonIn =
            serde_json::from_str(text).map_err(|e| GmmError::Parse { format: "JSON", message: e.to_string() })?;
        raw.into_mixture()
    }

    /// Reads the mixture from a JSON value (for example a field of a larger file).
    pub fn from_json_value(value: serde_json::Value) -> Result<Mixture> {
        let raw: MixtureJsonIn =
            serde_json::from_value(value).map_err(|e| GmmError::Parse { format: "JSON", message: e.to_string() })?;
        raw.into_mixture()
    }

    /// The JSON form, pretty-printed, covariances full; numbers round-trip exactly.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(&MixtureRepr::from_mixture(self)).expect("finite numbers always serialise")
    }

    /// The JSON form as a value.
    pub fn to_json_value(&self) -> serde_json::Value {
        serde_json::to_value(MixtureRepr::from_mixture(self)).expect("finite numbers always serialise")
    }

    /// Parses postcard bytes. Trailing bytes are an error (a corrupt or concatenated file).
    pub fn from_postcard(bytes: &[u8]) -> Result<Mixture> {
        let (raw, rest): (MixtureRepr, &[u8]) = postcard::take_from_bytes(bytes)
            .map_err(|e| GmmError::Parse { format: "postcard", message: e.to_string() })?;
        if !rest.is_empty() {
            return Err(GmmError::Parse { format: "postcard", message: format!("{} trailing bytes", rest.len()) });
        }
        raw.into_mixture()
    }

    /// The postcard encoding.
    pub fn to_postcard(&self) -> Vec<u8> {
        postcard::to_stdvec(&MixtureRepr::from_mixture(self)).expect("serialising to memory cannot fail")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_scikit_learn_names_and_forms() {
        let full = r#"{"weights_": [0.5, 0.5], "means_": [[0, 1], [2, 3]],
            "covariances_": [[[1, 0.5], [0.5, 2]], [[1, 0], [0, 1]]], "converged_": true}"#;
        let m = Mixture::from_json_str(full).unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m.components()[0].covariance(), &[1.0, 0.5, 0.5, 2.0]);
        let diag = r#"{"weights": [1.0], "means": [[0, 1]], "covariances": [[2, 3]]}"#;
        assert_eq!(Mixture::from_json_str(diag).unwrap().components()[0].covariance(), &[2.0, 0.0, 0.0, 3.0]);
        let sph = r#"{"weights": [1.0], "means": [[0, 1]], "covariances": [4]}"#;
        assert_eq!(Mixture::from_json_str(sph).unwrap().components()[0].covariance(), &[4.0, 0.0, 0.0, 4.0]);
    }

    #[test]
    fn errors_name_the_problem() {
        let bad_weights = r#"{"weights": [0.5, 0.6], "means": [[0], [1]], "covariances": [[[1]], [[1]]]}"#;
        assert!(matches!(Mixture::from_json_str(bad_weights), Err(GmmError::WeightsNotNormalised { .. })));
        let bad_dim = r#"{"weights": [0.5, 0.5], "means": [[0], [1, 2]], "covariances": [[[1]], [[1]]]}"#;
        let e = Mixture::from_json_str(bad_dim).unwrap_err().to_string();
        assert!(e.contains("component 1"), "{e}");
        let syntax = "{\"weights\": [1.0],\n \"means\": [[0]] \"covariances\": [[[1]]]}";
        let e = Mixture::from_json_str(syntax).unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = Mixture::from_postcard(&[1, 2, 3]).unwrap_err();
        assert!(matches!(e, GmmError::Parse { format: "postcard", .. }), "{e:?}");
    }
}
