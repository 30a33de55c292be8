//! Emission of the no_std module (see issue 3).
