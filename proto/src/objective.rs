//! `Objective` → the core's term specifications, validated.

use crate::error::{FieldError, bounded_id, clip, coordinate, non_negative, size, within};
use crate::v1;
use taskspace_core::{Selector, TermKind, TermSpec};

/// Largest weight of one term: with coordinates within ±1e4 m every weighted cost stays
/// finite.
pub const MAX_WEIGHT: f64 = 1e6;

/// Most terms in one objective.
pub const MAX_TERMS: usize = 64;

/// Most selectors in one term.
pub const MAX_SELECTORS: usize = 1024;

/// The objective's terms, each validated; selectors are resolved later against the scene.
pub fn terms_from(msg: &v1::Objective) -> Result<Vec<TermSpec>, FieldError> {
    let v1::Objective { terms } = msg;
    if terms.is_empty() {
        return Err(FieldError::new(
            "objective.terms",
            "needs at least one term",
        ));
    }
    if terms.len() > MAX_TERMS {
        return Err(FieldError::new(
            "objective.terms",
            format!("{} terms exceed the limit of {MAX_TERMS}", terms.len()),
        ));
    }
    terms
        .iter()
        .enumerate()
        .map(|(k, t)| term_from(k, t))
        .collect()
}

fn term_from(k: usize, t: &v1::Term) -> Result<TermSpec, FieldError> {
    let path = format!("objective.terms[{k}]");
    let v1::Term {
        kind,
        select,
        weight,
        target,
        period,
    } = t;
    let kind = match v1::TermKind::try_from(*kind) {
        Ok(v1::TermKind::Spread) => TermKind::Spread,
        Ok(v1::TermKind::Distance) => TermKind::Distance,
        Ok(v1::TermKind::Centroid) => TermKind::Centroid,
        Ok(v1::TermKind::Align) => TermKind::Align,
        Ok(v1::TermKind::Unspecified) | Err(_) => {
            return Err(FieldError::new(
                format!("{path}.kind"),
                format!("must be SPREAD, DISTANCE, CENTROID or ALIGN, got {kind}"),
            ));
        }
    };
    if select.is_empty() {
        return Err(FieldError::new(
            format!("{path}.select"),
            "needs at least one selector (`*`, `class:NAME`, `id:NAME`)",
        ));
    }
    if select.len() > MAX_SELECTORS {
        return Err(FieldError::new(
            format!("{path}.select"),
            format!(
                "{} selectors exceed the limit of {MAX_SELECTORS}",
                select.len()
            ),
        ));
    }
    let select = select
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let field = format!("{path}.select[{i}]");
            bounded_id(field.clone(), s)?;
            Selector::parse(s).map_err(|_| {
                FieldError::new(
                    field,
                    format!(
                        "selector {:?} is not `*`, `class:NAME` or `id:NAME`",
                        clip(s)
                    ),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let target = match target {
        Some(v1::Point2 { x, y }) => Some([
            coordinate(format!("{path}.target.x"), *x)?,
            coordinate(format!("{path}.target.y"), *y)?,
        ]),
        None => None,
    };
    let period = period
        .map(|p| size(format!("{path}.period"), p))
        .transpose()?;
    Ok(TermSpec {
        kind,
        select,
        weight: within(
            format!("{path}.weight"),
            non_negative(format!("{path}.weight"), *weight)?,
            MAX_WEIGHT,
        )?,
        target,
        period,
    })
}
