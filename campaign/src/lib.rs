//! Campaigns of many granrot-sim runs: skeleton.
