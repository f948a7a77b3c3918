//! The one error type of the classify module.

use std::path::PathBuf;

/// Why loading, saving, training or running a classifier failed. File errors carry the path;
/// CSV errors the line (1-based) and column name; model errors the problem in words.
#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// The file is not valid JSON for this model type (serde's message says where).
    #[error("{path}: corrupt model file: {source}")]
    Json { path: PathBuf, source: serde_json::Error },
    /// The file's `format` tag is not the one expected (e.g. an SVM file given as a kNN model).
    #[error("{path}: format is {found:?}, expected {expected:?}")]
    Format { path: PathBuf, found: String, expected: &'static str },
    /// The file was written by another (newer or older) format version.
    #[error("{path}: format version {found} is not supported (this build reads version {supported})")]
    Version { path: PathBuf, found: u32, supported: u32 },
    /// A feature vector has the wrong length (model trained for another window, or bad input).
    #[error("{path}: {what} has {found} features, expected {expected}")]
    FeatureLength { path: PathBuf, what: String, expected: usize, found: usize },
    /// Any other invalid content of a model file (NaN, empty set, unknown class, bad k, ...).
    #[error("{path}: {problem}")]
    InvalidModel { path: PathBuf, problem: String },
    /// A CSV data set line could not be parsed.
    #[error("{path}:{line}: column {column:?}: {problem}")]
    Csv { path: PathBuf, line: usize, column: String, problem: String },
    /// Training input is unusable (empty, one class only, NaN, mixed lengths, bad parameter).
    #[error("training: {0}")]
    Training(String),
    /// A feature vector given to `predict` has the wrong length or is not finite.
    #[error("input: {0}")]
    Input(String),
    /// An OpenCV call failed; `context` says which step.
    #[error("OpenCV {context}: {source}")]
    OpenCv { context: &'static str, source: opencv::Error },
}

impl ClassifyError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ClassifyError::Io { path: path.to_path_buf(), source }
    }
    pub(crate) fn invalid(path: &std::path::Path, problem: impl Into<String>) -> Self {
        ClassifyError::InvalidModel { path: path.to_path_buf(), problem: problem.into() }
    }
}
