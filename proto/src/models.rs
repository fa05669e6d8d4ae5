//! `ActionModel`s → one core action model per movable object, validated: every movable
//! object needs all six primitives, from a model of its own id or of its class (an id's model
//! wins, primitive by primitive).

use crate::error::{FieldError, finite, non_negative};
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
    let mut by_id: HashMap<&str, Table6> = HashMap::new();
    let mut by_class: HashMap<&str, Table6> = HashMap::new();
    for (k, m) in models.iter().enumerate() {
        let path = format!("models[{k}]");
        let v1::ActionModel { key, primitives } = m;
        let slot = match key {
            Some(v1::action_model::Key::ObjectId(id)) => {
                if scene.object_index(id).is_none() {
                    return Err(FieldError::new(
                        format!("{path}.object_id"),
                        format!("{id:?} is not a movable object of the scene"),
                    ));
                }
                by_id.entry(id.as_str()).or_default()
            }
            Some(v1::action_model::Key::ClassName(c)) => {
                if !scene.objects.iter().any(|o| &o.class == c) {
                    return Err(FieldError::new(
                        format!("{path}.class_name"),
                        format!("no movable object has class {c:?}"),
                    ));
                }
                by_class.entry(c.as_str()).or_default()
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
            let own = by_id.get(o.id.as_str());
            let shared = by_class.get(o.class.as_str());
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
                                    o.id, o.class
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
    let mut cov = [[0.0; 3]; 3];
    match (covariance.len(), std) {
        (9, _) => {
            for (i, v) in covariance.iter().enumerate() {
                cov[i / 3][i % 3] = finite(format!("{path}.covariance[{i}]"), *v)?;
            }
        }
        (0, Some(s)) => {
            let s = displacement_from(&format!("{path}.std"), s)?;
            for (i, v) in [s.dx, s.dy, s.dtheta].into_iter().enumerate() {
                cov[i][i] = non_negative(format!("{path}.std"), v)?.powi(2);
            }
        }
        (0, None) => {}
        (n, _) => {
            return Err(FieldError::new(
                format!("{path}.covariance"),
                format!("needs 9 entries (row-major 3x3) or none, got {n}"),
            ));
        }
    }
    Ok((
        p,
        PrimitiveModel {
            mean,
            covariance: cov,
            samples: *samples,
        },
    ))
}

/// A displacement, every component finite.
pub fn displacement_from(path: &str, d: &v1::Displacement) -> Result<Displacement, FieldError> {
    let v1::Displacement { dx, dy, dtheta } = *d;
    Ok(Displacement {
        dx: finite(format!("{path}.dx"), dx)?,
        dy: finite(format!("{path}.dy"), dy)?,
        dtheta: finite(format!("{path}.dtheta"), dtheta)?,
    })
}
