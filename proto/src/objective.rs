//! `Objective` → the core's term specifications, validated.

use crate::error::{FieldError, finite, non_negative, positive};
use crate::v1;
use taskspace_core::{Selector, TermKind, TermSpec};

/// The objective's terms, each validated; selectors are resolved later against the scene.
pub fn terms_from(msg: &v1::Objective) -> Result<Vec<TermSpec>, FieldError> {
    let v1::Objective { terms } = msg;
    if terms.is_empty() {
        return Err(FieldError::new(
            "objective.terms",
            "needs at least one term",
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
    let select = select
        .iter()
        .enumerate()
        .map(|(i, s)| {
            Selector::parse(s)
                .map_err(|e| FieldError::new(format!("{path}.select[{i}]"), e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let target = match target {
        Some(v1::Point2 { x, y }) => Some([
            finite(format!("{path}.target.x"), *x)?,
            finite(format!("{path}.target.y"), *y)?,
        ]),
        None => None,
    };
    let period = period
        .map(|p| positive(format!("{path}.period"), p))
        .transpose()?;
    Ok(TermSpec {
        kind,
        select,
        weight: non_negative(format!("{path}.weight"), *weight)?,
        target,
        period,
    })
}
