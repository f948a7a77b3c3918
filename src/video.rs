//! Video I/O through OpenCV: reading any `VideoCapture` source, writing AVI files and PNG masks.
