//! Classifiers: shape-feature kNN (omni) and HOG + linear SVM (PTZ).
//!
//! - [`features`]: per-blob shape features (area, elongation, H/W in image or radial axes).
//! - [`knn`]: the omni kNN (k = 5) over z-scored shape features, with its JSON model file.
//! - [`dataset`]: the omni training-sample CSV, kNN training from a directory, per-blob and
//!   per-object confusion matrices, and the H/W-mode / area-scale comparison.
//! - [`hog`]: crop (enlarge to 1:1 or 1:2.5, pad, resize) + HOG descriptors ([`hog_fast`]: ours,
//!   equal to OpenCV's to float rounding and ~2.8x faster; OpenCV's stays as the reference).
//! - [`crop_fast`]: the same crop in one pass from the colour frame (no OpenCV), for the PTZ loop.
//! - [`svm`]: binary linear SVMs (pedestrian/motorcycle, car/van, H/W decider), their JSON model
//!   files, a dual-coordinate-descent trainer (linfa-svm's O(n²) kernel matrix does not fit) and
//!   box augmentation; [`svm::PtzClassifier`] answers PTZ-only and hybrid for one view.
//!
//! Every fallible function returns [`ClassifyError`], whose messages name the file (and line,
//! column or field) and the problem.

pub mod crop_fast;
pub mod dataset;
pub mod error;
pub mod features;
pub mod hog;
pub mod hog_fast;
pub mod knn;
pub mod svm;

pub use error::ClassifyError;
