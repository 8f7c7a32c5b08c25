//! The granrot file format (placeholder, being built).
