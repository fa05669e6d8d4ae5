//! `ActionModel`s → one core action model per movable object, validated: every movable
//! object needs all six primitives, from a model of its own id or of its class (an id's model
//! wins, primitive by primitive).

use crate::error::{FieldError, MAX_COORDINATE, bounded_id, clip, coordinate, within};
use crate::v1;
use std::collections::HashMap;
use taskspace_core::{ActionModel, Displacement, Primitive, PrimitiveModel, Scene};

/// A primitive of the wire enum.
pub fn primitive_from(field: &str, p: i32) -> Result<Primitive, FieldError> {
    match v1::Primitive::try_from(p) {
        Ok(v1::Primitive::PushPosX) => Ok(Primitive::PushPosX),
        Ok(v1::Primitive::PushNegX) => Ok(Primitive::PushNegX),
        Ok(v1::Primitive::PushPosY) => Ok(Primitive::PushPosY),
        Ok(v1::Primitive::PushNegY) => Ok(Primitive::PushNegY),
        Ok(v1::Primitive::RotPos) => Ok(Primitive::RotPos),
        Ok(v1::Primitive::RotNeg) => Ok(Primitive::RotNeg),
        Ok(v1::Primitive::Unspecified) | Err(_) => Err(FieldError::new(
            field,
            format!("must be one of the six primitives, got {p}"),
        )),
    }
}

/// The wire enum of a primitive.
pub fn primitive_to(p: Primitive) -> v1::Primitive {
    match p {
        Primitive::PushPosX => v1::Primitive::PushPosX,
        Primitive::PushNegX => v1::Primitive::PushNegX,
        Primitive::PushPosY => v1::Primitive::PushPosY,
        Primitive::PushNegY => v1::Primitive::PushNegY,
        Primitive::RotPos => v1::Primitive::RotPos,
        Primitive::RotNeg => v1::Primitive::RotNeg,
    }
}

type Table6 = [Option<PrimitiveModel>; 6];

/// One model per movable object of `scene`, in scene order.
pub fn models_from(
    scene: &Scene,
    models: &[v1::ActionModel],
) -> Result<Vec<ActionModel>, FieldError> {
    let mut by_id: HashMap<&str, (usize, Table6)> = HashMap::new();
    let mut by_class: HashMap<&str, (usize, Table6)> = HashMap::new();
    for (k, m) in models.iter().enumerate() {
        let path = format!("models[{k}]");
        let v1::ActionModel { key, primitives } = m;
        let slot = match key {
            Some(v1::action_model::Key::ObjectId(id)) => {
                let field = format!("{path}.object_id");
                bounded_id(&field, id)?;
                if scene.object_index(id).is_none() {
                    return Err(FieldError::new(
                        field,
                        format!("{:?} is not a movable object of the scene", clip(id)),
                    ));
                }
                first_of(&mut by_id, id, k, &field, "object")?
            }
            Some(v1::action_model::Key::ClassName(c)) => {
                let field = format!("{path}.class_name");
                bounded_id(&field, c)?;
                if !scene.objects.iter().any(|o| &o.class == c) {
                    return Err(FieldError::new(
                        field,
                        format!("no movable object has class {:?}", clip(c)),
                    ));
                }
                first_of(&mut by_class, c, k, &field, "class")?
            }
            None => {
                return Err(FieldError::new(
                    format!("{path}.key"),
                    "needs object_id or class_name",
                ));
            }
        };
        for (i, pm) in primitives.iter().enumerate() {
            let ppath = format!("{path}.primitives[{i}]");
            let (p, model) = primitive_model_from(&ppath, pm)?;
            if slot[p.index()].replace(model).is_some() {
                return Err(FieldError::new(
                    format!("{ppath}.primitive"),
                    format!("{p} is given twice"),
                ));
            }
        }
    }
    scene
        .objects
        .iter()
        .map(|o| {
            let own = by_id.get(o.id.as_str()).map(|(_, t)| t);
            let shared = by_class.get(o.class.as_str()).map(|(_, t)| t);
            let table: Result<Vec<PrimitiveModel>, FieldError> = Primitive::ALL
                .iter()
                .map(|p| {
                    own.and_then(|t| t[p.index()].clone())
                        .or_else(|| shared.and_then(|t| t[p.index()].clone()))
                        .ok_or_else(|| {
                            FieldError::new(
                                "models",
                                format!(
                                    "no model of {p} for object {:?} (class {:?})",
                                    clip(&o.id),
                                    clip(&o.class)
                                ),
                            )
                        })
                })
                .collect();
            let table: [PrimitiveModel; 6] = table?.try_into().expect("six primitives");
            Ok(ActionModel::new(table))
        })
        .collect()
}

/// The table of the model keyed `key`, first given at `models[k]`: a key given again is an
/// error at `field` naming the model it repeats (`kind` is `object` or `class`).
fn first_of<'a, 't>(
    tables: &'t mut HashMap<&'a str, (usize, Table6)>,
    key: &'a str,
    k: usize,
    field: &str,
    kind: &str,
) -> Result<&'t mut Table6, FieldError> {
    let (first, table) = tables.entry(key).or_insert((k, Default::default()));
    if *first != k {
        return Err(FieldError::new(
            field,
            format!(
                "{kind} {:?} is given twice (first at models[{first}])",
                clip(key)
            ),
        ));
    }
    Ok(table)
}

fn primitive_model_from(
    path: &str,
    pm: &v1::PrimitiveModel,
) -> Result<(Primitive, PrimitiveModel), FieldError> {
    let v1::PrimitiveModel {
        primitive,
        mean,
        covariance,
        std,
        samples,
    } = pm;
    let p = primitive_from(&format!("{path}.primitive"), *primitive)?;
    let mean = displacement_from(
        &format!("{path}.mean"),
        mean.as_ref()
            .ok_or_else(|| FieldError::new(format!("{path}.mean"), "is required"))?,
    )?;
    let cov = match (covariance.len(), std) {
        (9, Some(_)) => {
            return Err(FieldError::new(
                format!("{path}.std"),
                "give covariance or std, not both",
            ));
        }
        (9, None) => covariance_from(&format!("{path}.covariance"), covariance)?,
        (0, Some(s)) => {
            let field = format!("{path}.std");
            let s = displacement_from(&field, s)?;
            let mut cov = [[0.0; 3]; 3];
            for (i, (name, v)) in [("dx", s.dx), ("dy", s.dy), ("dtheta", s.dtheta)]
                .into_iter()
                .enumerate()
            {
                if v < 0.0 {
                    return Err(FieldError::new(
                        format!("{field}.{name}"),
                        format!("must not be negative, got {v}"),
                    ));
                }
                cov[i][i] = v * v;
            }
            cov
        }
        (0, None) => [[0.0; 3]; 3],
        (n, _) => {
            return Err(FieldError::new(
                format!("{path}.covariance"),
                format!("needs 9 entries (row-major 3x3) or none, got {n}"),
            ));
        }
    };
    Ok((
        p,
        PrimitiveModel {
            mean,
            covariance: cov,
            samples: *samples,
        },
    ))
}

/// A displacement, every component finite and within the physical range
/// ([`MAX_COORDINATE`]).
pub fn displacement_from(path: &str, d: &v1::Displacement) -> Result<Displacement, FieldError> {
    let v1::Displacement { dx, dy, dtheta } = *d;
    Ok(Displacement {
        dx: coordinate(format!("{path}.dx"), dx)?,
        dy: coordinate(format!("{path}.dy"), dy)?,
        dtheta: coordinate(format!("{path}.dtheta"), dtheta)?,
    })
}

/// Largest asymmetry `|Σ_ij − Σ_ji|` accepted, relative to the largest entry (rounding in a
/// client's estimate, not a different matrix).
pub const SYMMETRY_TOLERANCE: f64 = 1e-9;

#[allow(clippy::needless_range_loop)] // index notation mirrors the matrix algebra
/// A 3×3 covariance (row-major): finite entries within `MAX_COORDINATE²`, non-negative
/// variances, symmetric within [`SYMMETRY_TOLERANCE`] (then symmetrised) and positive
/// semi-definite: a Cholesky factorisation of `Σ + jitter·I` must succeed, `jitter` a
/// `1e-9` share of the largest variance.
pub fn covariance_from(path: &str, entries: &[f64]) -> Result<[[f64; 3]; 3], FieldError> {
    let mut cov = [[0.0; 3]; 3];
    for (i, v) in entries.iter().enumerate() {
        cov[i / 3][i % 3] = within(format!("{path}[{i}]"), *v, MAX_COORDINATE * MAX_COORDINATE)?;
    }
    for i in 0..3 {
        if cov[i][i] < 0.0 {
            return Err(FieldError::new(
                format!("{path}[{}]", 4 * i),
                format!("a variance must not be negative, got {}", cov[i][i]),
            ));
        }
    }
    let scale = cov.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..3 {
        for j in i + 1..3 {
            if (cov[i][j] - cov[j][i]).abs() > SYMMETRY_TOLERANCE * scale.max(f64::MIN_POSITIVE) {
                return Err(FieldError::new(
                    format!("{path}[{}]", 3 * j + i),
                    format!(
                        "must equal entry [{}] ({}) for a symmetric matrix, got {}",
                        3 * i + j,
                        cov[i][j],
                        cov[j][i]
                    ),
                ));
            }
            let mean = (cov[i][j] + cov[j][i]) / 2.0;
            cov[i][j] = mean;
            cov[j][i] = mean;
        }
    }
    let jitter = 1e-9 * (0..3).fold(0.0f64, |m, i| m.max(cov[i][i])) + 1e-300;
    if !cholesky_succeeds(&cov, jitter) {
        return Err(FieldError::new(
            path,
            "must be positive semi-definite (a covariance); its Cholesky factorisation fails",
        ));
    }
    Ok(cov)
}

#[allow(clippy::needless_range_loop)]
/// Whether `a + jitter·I` has a Cholesky factor (is positive definite).
fn cholesky_succeeds(a: &[[f64; 3]; 3], jitter: f64) -> bool {
    let mut l = [[0.0f64; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let mut sum = a[i][j] + if i == j { jitter } else { 0.0 };
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                // NaN fails too.
                if sum.is_nan() || sum <= 0.0 {
                    return false;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(m: [[f64; 3]; 3]) -> Vec<f64> {
        m.iter().flatten().copied().collect()
    }

    #[test]
    fn covariances_must_be_symmetric_psd_with_non_negative_variances() {
        let good = [[4e-4, 1e-5, 0.0], [1e-5, 1e-4, 0.0], [0.0, 0.0, 1e-3]];
        assert_eq!(covariance_from("c", &flat(good)).unwrap(), good);
        // Semi-definite (a zero row) and all-zero are covariances too.
        assert!(covariance_from("c", &[0.0; 9]).is_ok());
        let singular = [[1e-4, 1e-4, 0.0], [1e-4, 1e-4, 0.0], [0.0, 0.0, 0.0]];
        assert!(covariance_from("c", &flat(singular)).is_ok());

        let mut negative = good;
        negative[1][1] = -1e-4;
        let e = covariance_from("m.covariance", &flat(negative)).unwrap_err();
        assert_eq!(e.field, "m.covariance[4]", "{e}");

        let mut asymmetric = good;
        asymmetric[0][1] = 2e-5;
        let e = covariance_from("m.covariance", &flat(asymmetric)).unwrap_err();
        assert_eq!(e.field, "m.covariance[3]", "{e}");

        // Symmetric, non-negative variances, but an eigenvalue below zero.
        let not_psd = [[1e-4, 1e-3, 0.0], [1e-3, 1e-4, 0.0], [0.0, 0.0, 1e-4]];
        let e = covariance_from("m.covariance", &flat(not_psd)).unwrap_err();
        assert_eq!(e.field, "m.covariance");
        assert!(e.reason.contains("positive semi-definite"), "{e}");

        assert!(covariance_from("c", &[1e300; 9]).is_err());
    }

    #[test]
    fn a_model_gives_covariance_or_std_not_both() {
        let d = v1::Displacement {
            dx: 0.01,
            dy: 0.0,
            dtheta: 0.0,
        };
        let pm = v1::PrimitiveModel {
            primitive: v1::Primitive::PushPosX as i32,
            mean: Some(d),
            covariance: vec![1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4],
            std: Some(d),
            samples: 3,
        };
        let e = primitive_model_from("models[0].primitives[0]", &pm).unwrap_err();
        assert_eq!(e.field, "models[0].primitives[0].std");
        let negative_std = v1::PrimitiveModel {
            covariance: vec![],
            std: Some(v1::Displacement { dx: -0.01, ..d }),
            ..pm.clone()
        };
        let e = primitive_model_from("m", &negative_std).unwrap_err();
        assert_eq!(e.field, "m.std.dx");
        let huge_mean = v1::PrimitiveModel {
            covariance: vec![],
            std: None,
            mean: Some(v1::Displacement { dx: 1e307, ..d }),
            ..pm
        };
        let e = primitive_model_from("m", &huge_mean).unwrap_err();
        assert_eq!(e.field, "m.mean.dx");
    }
}
