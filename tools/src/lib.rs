//! Analysis library (placeholder, being built).
