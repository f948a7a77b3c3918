//! Classifiers: shape-feature kNN (omni) and HOG + linear SVM (PTZ).
