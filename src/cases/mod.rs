//! The case layer: the serde case types, their JSON Schema, validation with field paths, the
//! geometry builders that lay particles out, and the reference solutions runs are scored against.

pub mod build;
pub mod fluid;
pub mod heat;
pub mod model;
pub mod reference;
pub mod shipped;
pub mod validate;

pub use model::Case;
pub use validate::FieldError;

/// Why a case was rejected.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    /// Not JSON, or JSON of the wrong shape; `path` is where the parser stopped.
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    /// Parsed, but some fields are invalid.
    #[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldError>),
}

impl CaseError {
    /// The field errors (a parse error is one, at the parser's path).
    pub fn field_errors(&self) -> Vec<FieldError> {
        match self {
            CaseError::Parse { path, message } => vec![FieldError {
                path: path.clone(),
                message: message.clone(),
            }],
            CaseError::Invalid(v) => v.clone(),
        }
    }

    /// True when the input was not even well-formed JSON (as opposed to a wrong shape/value).
    pub fn is_syntax(&self) -> bool {
        matches!(self, CaseError::Parse { message, .. } if message.starts_with("invalid JSON"))
    }
}

/// Parses and validates a case from JSON text.
pub fn parse_case(json: &str) -> Result<Case, CaseError> {
    // Well-formedness first: serde_json reports some shape errors (an extra key inside an
    // externally tagged enum) as syntax errors, so "invalid JSON" is decided on its own.
    if let Err(e) = serde_json::from_str::<serde::de::IgnoredAny>(json) {
        return Err(CaseError::Parse {
            path: format!("line {} column {}", e.line(), e.column()),
            message: format!("invalid JSON: {e}"),
        });
    }
    let de = &mut serde_json::Deserializer::from_str(json);
    let case: Case = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        CaseError::Parse {
            path: if path == "." {
                "(root)".to_owned()
            } else {
                path
            },
            // serde_json appends " at line L column C"; kept, it helps editors.
            message: e.into_inner().to_string(),
        }
    })?;
    let errors = validate::validate(&case);
    if errors.is_empty() {
        Ok(case)
    } else {
        Err(CaseError::Invalid(errors))
    }
}

/// The JSON Schema of a case document (checked in at `api/case.schema.json`).
pub fn case_schema() -> serde_json::Value {
    let schema = schemars::schema_for!(Case);
    serde_json::to_value(schema).unwrap_or(serde_json::Value::Null)
}
