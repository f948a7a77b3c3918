//! Evaluation metrics: confusion matrices, CLEAR MOT / ID metrics, scoring the omni system on
//! simulated ground truth. Everything here takes plain inputs (boxes, ids, classes), never
//! simulator or pipeline types, so the same code scores the simulator, real footage and files.

pub mod confusion;
pub mod mot;
pub mod omni_score;

use std::path::PathBuf;

pub use confusion::{ClassScores, ConfusionMatrix, ConfusionReport, PerClass};
pub use mot::{
    format_mot, parse_mot, read_mot_file, score_mot_files, write_mot_file, MotAccumulator, MotBox, MotFrame, MotRole,
    MotSummary,
};
pub use omni_score::{
    score_omni, CountingScore, GtObjectInfo, GtObservation, ObjectResult, OmniFrame, OmniScore, OmniScoreConfig,
    OmniScorer, SystemTrack,
};

/// Errors of the evaluation module; each names the file and line, or the frame and id, at fault.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A MOT file could not be read.
    #[error("cannot read MOT file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    /// A MOT file could not be written.
    #[error("cannot write MOT file {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    /// A line of a MOT file is malformed (1-based line number).
    #[error("{path}:{line}: {problem}")]
    Parse { path: PathBuf, line: usize, problem: String },
    /// The same id appears twice among one frame's ground-truth or hypothesis boxes.
    #[error("frame {frame}: {side} id {id} appears more than once")]
    DuplicateId { frame: u64, side: &'static str, id: u64 },
    /// A ground-truth observation names an object missing from the object list.
    #[error("frame {frame}: ground-truth object {id} is not in the object list")]
    UnknownObject { frame: u64, id: u64 },
    /// The object list holds the same id twice.
    #[error("object list: id {id} appears more than once")]
    DuplicateObject { id: u64 },
    /// A scoring parameter is out of range.
    #[error("omni score config: {field} {problem}")]
    Config { field: &'static str, problem: String },
}
