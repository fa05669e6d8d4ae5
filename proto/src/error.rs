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
