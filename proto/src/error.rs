//! Errors at the edge, and their one mapping into gRPC statuses.

/// A request field that is wrong, by path (`scene.objects[2].shape.box.length`) and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct FieldError {
    /// Path of the field in the request.
    pub field: String,
    /// Why it is wrong.
    pub reason: String,
}

impl FieldError {
    /// A field error.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        FieldError {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Everything a service answers with other than success.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ApiError {
    /// The request is malformed: `INVALID_ARGUMENT`.
    #[error(transparent)]
    Invalid(#[from] FieldError),
    /// The request is well-formed but the world forbids it: `FAILED_PRECONDITION`.
    #[error("{0}")]
    Precondition(String),
    /// Something the request names does not exist: `NOT_FOUND`.
    #[error("{0}")]
    NotFound(String),
    /// The server is at a limit (too many jobs, too large): `RESOURCE_EXHAUSTED`.
    #[error("{0}")]
    Exhausted(String),
    /// A bug or a failed worker: `INTERNAL`.
    #[error("{0}")]
    Internal(String),
}

impl From<ApiError> for tonic::Status {
    fn from(e: ApiError) -> Self {
        let message = e.to_string();
        match e {
            ApiError::Invalid(_) => tonic::Status::invalid_argument(message),
            ApiError::Precondition(_) => tonic::Status::failed_precondition(message),
            ApiError::NotFound(_) => tonic::Status::not_found(message),
            ApiError::Exhausted(_) => tonic::Status::resource_exhausted(message),
            ApiError::Internal(_) => tonic::Status::internal(message),
        }
    }
}

/// Checks that a number is finite.
pub fn finite(field: impl Into<String>, v: f64) -> Result<f64, FieldError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldError::new(
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

/// Checks that a number is finite and strictly positive.
pub fn positive(field: impl Into<String>, v: f64) -> Result<f64, FieldError> {
    let field = field.into();
    let v = finite(field.clone(), v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(field, format!("must be positive, got {v}")))
    }
}

/// Checks that a number is finite and not negative.
pub fn non_negative(field: impl Into<String>, v: f64) -> Result<f64, FieldError> {
    let field = field.into();
    let v = finite(field.clone(), v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(
            field,
            format!("must not be negative, got {v}"),
        ))
    }
}

/// Unwraps a required message field.
pub fn required<T>(field: impl Into<String>, v: Option<T>) -> Result<T, FieldError> {
    v.ok_or_else(|| FieldError::new(field, "is required"))
}

/// Longest id, class name, selector or world id a request may carry, bytes.
pub const MAX_ID_BYTES: usize = 256;
/// Characters of a request's own value (an id, a selector) echoed in an error message; longer
/// values are cut there and end in `…`, so a status message stays small whatever was sent.
pub const ECHO_CHARS: usize = 64;
/// The physical range of the planner (meters, and radians for headings): every coordinate,
/// size, target and displacement must lie within ±this.
pub const MAX_COORDINATE: f64 = 1e4;

/// At most [`ECHO_CHARS`] characters of `value`, then `…`: the one way an error message quotes
/// what a request sent.
pub fn clip(value: &str) -> String {
    match value.char_indices().nth(ECHO_CHARS) {
        Some((at, _)) => format!("{}…", &value[..at]),
        None => value.to_string(),
    }
}

/// Checks that an id-like string (id, class name, selector, world id) is at most
/// [`MAX_ID_BYTES`] long.
pub fn bounded_id(field: impl Into<String>, value: &str) -> Result<&str, FieldError> {
    if value.len() > MAX_ID_BYTES {
        return Err(FieldError::new(
            field,
            format!(
                "is {} bytes long, more than the limit of {MAX_ID_BYTES} ({:?})",
                value.len(),
                clip(value)
            ),
        ));
    }
    Ok(value)
}

/// Checks that a number is finite and within ±`limit`.
pub fn within(field: impl Into<String>, v: f64, limit: f64) -> Result<f64, FieldError> {
    let field = field.into();
    let v = finite(field.clone(), v)?;
    if v.abs() > limit {
        return Err(FieldError::new(
            field,
            format!("must lie within ±{limit:e}, got {v:e}"),
        ));
    }
    Ok(v)
}

/// Checks that a coordinate is finite and within the planner's physical range
/// ([`MAX_COORDINATE`]).
pub fn coordinate(field: impl Into<String>, v: f64) -> Result<f64, FieldError> {
    within(field, v, MAX_COORDINATE)
}

/// Checks that a size is finite, positive and at most [`MAX_COORDINATE`].
pub fn size(field: impl Into<String>, v: f64) -> Result<f64, FieldError> {
    let field = field.into();
    let v = positive(field.clone(), v)?;
    within(field, v, MAX_COORDINATE)
}

/// Checks that a quantity derived from the request (a width, an area, a cost) is finite: the
/// fields may each be fine while their combination overflows.
pub fn derived_finite(field: impl Into<String>, what: &str, v: f64) -> Result<f64, FieldError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldError::new(
            field,
            format!("{what} is not a finite number ({v})"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_keeps_64_characters_and_marks_the_cut() {
        assert_eq!(clip("short"), "short");
        let long = "é".repeat(20_000);
        let c = clip(&long);
        assert_eq!(c.chars().count(), ECHO_CHARS + 1);
        assert!(c.ends_with('…'));
        assert_eq!(clip(&"a".repeat(64)), "a".repeat(64));
    }

    #[test]
    fn ids_are_bounded_and_echoed_clipped() {
        assert!(bounded_id("id", &"x".repeat(256)).is_ok());
        let e = bounded_id("scene.objects[0].id", &"x".repeat(16 * 1024)).unwrap_err();
        assert_eq!(e.field, "scene.objects[0].id");
        assert!(e.to_string().len() < 200, "{e}");
    }

    #[test]
    fn coordinates_are_bounded() {
        assert_eq!(coordinate("x", -1e4).unwrap(), -1e4);
        assert!(
            coordinate("x", 1e307)
                .unwrap_err()
                .to_string()
                .starts_with("x: must lie within")
        );
        assert!(size("r", 0.0).is_err());
        assert!(size("r", 2e4).is_err());
    }
}
