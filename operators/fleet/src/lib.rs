//! The fleet manager (work in progress).
#![warn(missing_docs)]
