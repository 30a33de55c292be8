//! SVG plots shared by `mpcgen` and `formation`.
