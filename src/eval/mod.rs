//! Evaluation metrics: confusion matrices, CLEAR MOT / ID metrics, PTZ framing.
