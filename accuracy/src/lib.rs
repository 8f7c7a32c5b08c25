//! Speed against accuracy for the discrete-particle model (issue 6): skeleton.
